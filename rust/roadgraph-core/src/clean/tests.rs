use super::*;
use crate::raster::Canvas;
use crate::skeleton::parse_mask;
use proptest::prelude::*;

const W: usize = 64;

fn draw(segs: &[([f32; 2], [f32; 2])], width: f32) -> Vec<u8> {
    let mut m = vec![0u8; W * W];
    let mut c = Canvas::new(&mut m, W, W).unwrap();
    for &(a, b) in segs {
        c.segment(a, b, width, 1);
    }
    m
}

/// The vertical test road (x = 32, top to bottom, `width` px).
fn vertical_road(width: f32) -> Vec<u8> {
    draw(&[([32.0, 0.0], [32.0, 63.0])], width)
}

/// [`vertical_road`] and a copy of it with a road disc of radius `r` at `c`.
fn road_and_disc(width: f32, c: [f32; 2], r: f32) -> (Vec<u8>, Vec<u8>) {
    let road = vertical_road(width);
    let mut m = road.clone();
    Canvas::new(&mut m, W, W).unwrap().disc(c, r, 1);
    (road, m)
}

fn clean(m: &[u8], p: &CleanParams) -> (Vec<u8>, CleanReport) {
    let mut out = vec![0u8; m.len()];
    let rep = clean_into(Prob::Mask(m), W, W, p, &ClassicParams::default(), &mut out).unwrap();
    (out, rep)
}

fn parse(m: &[u8]) -> Graph {
    parse_mask(m, W, W, &ClassicParams::default()).unwrap()
}

#[test]
fn a_speck_beside_a_road_is_removed() {
    let (road, m) = road_and_disc(5.0, [12.0, 30.0], 2.5);
    let (out, rep) = clean(&m, &CleanParams::default());
    assert_eq!(rep.specks, 1);
    assert_eq!(out, road);
    // a road cut by the border is kept, however short, unless tiny
    let stub = draw(&[([0.0, 10.0], [4.0, 10.0])], 5.0);
    let mut both = road.clone();
    for (o, s) in both.iter_mut().zip(&stub) {
        *o |= s;
    }
    assert_eq!(clean(&both, &CleanParams::default()).0, both);
}

#[test]
fn a_hole_in_a_road_is_filled() {
    let road = vertical_road(7.0);
    let mut m = road.clone();
    for y in 30..34 {
        m[y * W + 32] = 0;
        m[y * W + 33] = 0;
    }
    let (out, rep) = clean(&m, &CleanParams::default());
    assert_eq!((rep.holes, rep.bridges, rep.specks), (1, 0, 0));
    assert_eq!(out, road);
}

#[test]
fn a_gap_of_a_road_width_is_bridged() {
    let m = draw(&[([32.0, 0.0], [32.0, 27.0]), ([32.0, 33.0], [32.0, 63.0])], 5.0);
    // the gap: rows 30 .. 30 (5 px between the road ends' caps)
    assert_eq!(m[30 * W + 32], 0);
    let g0 = parse(&m);
    assert_eq!(g0.nodes.len(), 4, "{g0:?}");
    let (out, rep) = clean(&m, &CleanParams::default());
    assert_eq!(rep.bridges, 1);
    assert!((27..=33).all(|y| out[y * W + 32] == 1));
    let g = parse(&out);
    assert_eq!((g.nodes.len(), g.edges.len()), (2, 1), "{g:?}");
    // the same through the batch parse entry
    let gb = parse_batch(Prob::Mask(&m), 1, W, W, &CleanParams::default(), &ClassicParams::default()).unwrap();
    assert_eq!(gb[0], g);
}

#[test]
fn ends_far_apart_or_not_facing_are_not_bridged() {
    let p = CleanParams::default();
    // two parallel roads from the bottom ending side by side
    let m = draw(&[([24.0, 63.0], [24.0, 30.0]), ([38.0, 63.0], [38.0, 30.0])], 5.0);
    let (out, rep) = clean(&m, &p);
    assert_eq!(rep.bridges, 0);
    assert_eq!(out, m);
    // two collinear roads whose ends are 8 road widths apart: joined within 10 widths, not 6
    let far = draw(&[([32.0, 0.0], [32.0, 10.0]), ([32.0, 53.0], [32.0, 63.0])], 5.0);
    assert_eq!(clean(&far, &p).1.bridges, 1);
    assert_eq!(clean(&far, &CleanParams { bridge_length: 6.0, ..p }).1.bridges, 0);
    // an end beside a road, pointing along it
    let side = draw(&[([20.0, 0.0], [20.0, 63.0]), ([30.0, 63.0], [30.0, 30.0])], 5.0);
    assert_eq!(clean(&side, &p).1.bridges, 0);
}

#[test]
fn a_road_broken_into_dashes_is_joined_through_them() {
    // a vertical road 3 px wide from the bottom to y = 44, then dashes 7 px long (too short
    // to be roads of the parser's graph) 5 px apart, up to y = 9
    let mut segs = vec![([32.0, 63.0], [32.0, 44.0])];
    let mut y = 37.0;
    while y > 8.0 {
        segs.push(([32.0, y], [32.0, y - 4.0]));
        y -= 12.0;
    }
    let m = draw(&segs, 3.0);
    let g0 = parse(&m);
    let (out, rep) = clean(&m, &CleanParams::default());
    assert!(rep.bridges >= 3, "{rep:?}");
    let g = parse(&out);
    // one road from the bottom through every dash
    assert_eq!((g.nodes.len(), g.edges.len()), (2, 1), "{g0:?} -> {g:?}");
    assert!(g.nodes.iter().any(|n| n[1] < 12.0) && g.nodes.iter().any(|n| n[1] > 59.0), "{g:?}");
    // without the debris ends, the ray from the road's end crosses the dashes only as far as
    // chain_length: the road stops short of the last dash
    let off = CleanParams { debris_ratio: 0.0, ..CleanParams::default() };
    let g1 = parse(&clean(&m, &off).0);
    assert!(g1.nodes.iter().all(|n| n[1] > 12.0), "{g1:?}");
}

#[test]
fn a_road_ending_short_of_a_crossing_road_is_joined_to_it() {
    let m = draw(&[([0.0, 20.0], [63.0, 20.0]), ([32.0, 63.0], [32.0, 32.0])], 5.0);
    let g0 = parse(&m);
    assert_eq!((g0.nodes.len(), g0.edges.len()), (4, 2), "{g0:?}");
    let (out, rep) = clean(&m, &CleanParams::default());
    assert_eq!(rep.bridges, 1);
    let g = parse(&out);
    assert_eq!((g.nodes.len(), g.edges.len()), (4, 3), "{g:?}");
}

#[test]
fn a_bulge_adds_no_node() {
    let (_, m) = road_and_disc(5.0, [37.0, 30.0], 4.0);
    let (out, _) = clean(&m, &CleanParams::default());
    let g = parse(&out);
    assert_eq!((g.nodes.len(), g.edges.len()), (2, 1), "{g:?}");
}

#[test]
fn majority_filter_straightens_edges_and_keeps_thin_roads() {
    // a 2 px road with a 1 px bump and a 1 px dent; a 1 px line vanishes
    let mut m = vec![0u8; W * W];
    for x in 0..W {
        m[10 * W + x] = 1;
        m[11 * W + x] = 1;
        m[40 * W + x] = 1;
    }
    m[9 * W + 20] = 1;
    m[11 * W + 40] = 0;
    let mut img = BitImg::default();
    img.load(&m, W, W);
    let mut tmp = BitImg::default();
    let changed = majority(&mut img, &mut tmp);
    let mut out = vec![0u8; W * W];
    img.store(&mut out);
    let mut want = vec![0u8; W * W];
    for x in 0..W {
        want[10 * W + x] = 1;
        want[11 * W + x] = 1;
    }
    assert_eq!(out, want);
    assert_eq!(changed, 2 + W);
    // smoothing through the parameters
    let p = CleanParams { smooth: 0.5, ..CleanParams::default() };
    let road = vertical_road(5.0);
    let mut r = road.clone();
    r[20 * W + 35] = 1;
    let (o, rep) = clean(&r, &p);
    assert!(rep.smoothed > 0);
    assert_eq!(o[20 * W + 35], 0);
}

#[test]
fn soft_input_is_thresholded_by_hysteresis() {
    // a road at probability 0.9 fading to 0.4 along one end, and a 0.4 blob apart
    let road = vertical_road(5.0);
    let mut prob: Vec<f32> = road.iter().map(|&v| v as f32 * 0.9).collect();
    for y in 40..64 {
        for x in 30..35 {
            prob[y * W + x] = 0.4;
        }
    }
    for y in 10..20 {
        for x in 5..15 {
            prob[y * W + x] = 0.4;
        }
    }
    let mut out = vec![0u8; W * W];
    clean_into(Prob::F32(&prob), W, W, &CleanParams::default(), &ClassicParams::default(), &mut out).unwrap();
    assert_eq!(out, road);
}

#[test]
fn params_and_bad_input() {
    let p = CleanParams::default();
    p.validate().unwrap();
    assert_eq!(CleanParams::from_fields(&p.fields()).unwrap(), p);
    assert!(CleanParams::from_fields(&[("nope", 1.0)]).is_err());
    let bad = |q: CleanParams, name: &str| {
        let e = q.validate().unwrap_err().to_string();
        assert!(e.starts_with(name), "{e}");
    };
    bad(CleanParams { speck_area: -1.0, ..p }, "speck_area");
    bad(CleanParams { bridge_length: f32::NAN, ..p }, "bridge_length");
    bad(CleanParams { bridge_angle: 100.0, ..p }, "bridge_angle");
    bad(CleanParams { low: 0.7, ..p }, "low");
    bad(CleanParams { high: 0.0, ..p }, "high");
    bad(CleanParams { smooth: 9.0, ..p }, "smooth");
    let cp = ClassicParams::default();
    let mut out = vec![0u8; 16];
    assert!(clean_into(Prob::F32(&[f32::NAN; 16]), 4, 4, &p, &cp, &mut out).is_err());
    assert!(clean_into(Prob::F32(&[2.0; 16]), 4, 4, &p, &cp, &mut out).is_err());
    assert!(clean_into(Prob::Mask(&[0; 15]), 4, 4, &p, &cp, &mut out).is_err());
    assert!(clean_into(Prob::Mask(&[0; 16]), 4, 4, &p, &cp, &mut out[1..]).is_err());
    assert!(clean_into(Prob::Mask(&[]), 0, 0, &p, &cp, &mut []).is_err());
    assert!(clean_batch_into(Prob::Mask(&[0; 16]), 2, 4, 4, &p, &cp, &mut out).is_err());
    assert!(parse_batch(Prob::Mask(&[0; 16]), 1, 4, 4, &p, &ClassicParams { spur_factor: -1.0, ..cp }).is_err());
    assert!(clean_batch_into(Prob::Mask(&[]), 0, 4, 4, &p, &cp, &mut []).unwrap().is_empty());
}

fn random_mask(w: usize, h: usize, seed: u64, blobs: usize) -> Vec<u8> {
    let mut x = seed | 1;
    let mut next = move || {
        x ^= x << 13;
        x ^= x >> 7;
        x ^= x << 17;
        x
    };
    let mut m = vec![0u8; w * h];
    let mut c = Canvas::new(&mut m, w, h).unwrap();
    for _ in 0..blobs {
        let a = [(next() % w as u64) as f32, (next() % h as u64) as f32];
        let b = [(next() % w as u64) as f32, (next() % h as u64) as f32];
        let width = 1.0 + (next() % 8) as f32;
        if next() % 3 == 0 {
            c.disc(a, width * 0.6, 1);
        } else {
            c.segment(a, b, width, 1);
        }
    }
    // salt and pepper
    for _ in 0..(w * h / 50) {
        let i = (next() % (w * h) as u64) as usize;
        m[i] ^= 1;
    }
    m
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 48, ..ProptestConfig::default() })]
    /// Any mask: no panic, a 0/1 result, the same alone and in a batch, large components
    /// kept whole, and the batch parse equal to parsing the cleaned mask.
    #[test]
    fn any_mask_cleans_consistently(w in 2usize..80, h in 2usize..80, seed in any::<u64>(), blobs in 0usize..12) {
        let m = random_mask(w, h, seed, blobs);
        let p = CleanParams::default();
        let cp = ClassicParams::default();
        let mut out = vec![0u8; w * h];
        let rep = clean_into(Prob::Mask(&m), w, h, &p, &cp, &mut out).unwrap();
        prop_assert!(out.iter().all(|&v| v <= 1));
        let mut two = m.clone();
        two.extend_from_slice(&m);
        let mut o2 = vec![0u8; 2 * w * h];
        let reps = clean_batch_into(Prob::Mask(&two), 2, w, h, &p, &cp, &mut o2).unwrap();
        prop_assert_eq!(&o2[..w * h], &out[..]);
        prop_assert_eq!(&o2[w * h..], &out[..]);
        prop_assert_eq!(reps, vec![rep, rep]);
        // components at least as large as any speck threshold survive whole
        let mut img = BitImg::default();
        img.load(&m, w, h);
        let mut runs = Runs::default();
        runs.build(&img, true, true);
        let keep = p.speck_area.max(p.border_area) * rep.road_width * rep.road_width;
        for (y, rs) in runs.rows() {
            for r in rs {
                if runs.area[runs.comp[r] as usize] as f32 >= keep {
                    for x in runs.x0[r]..runs.x1[r] {
                        prop_assert_eq!(out[y * w + x as usize], 1);
                    }
                }
            }
        }
        let g = parse_batch(Prob::Mask(&m), 1, w, h, &p, &cp).unwrap();
        prop_assert_eq!(&g[0], &crate::skeleton::parse_mask(&out, w, h, &cp).unwrap());
        // probabilities of a binary mask give the same result
        let f: Vec<f32> = m.iter().map(|&v| v as f32).collect();
        let mut of = vec![0u8; w * h];
        clean_into(Prob::F32(&f), w, h, &p, &cp, &mut of).unwrap();
        prop_assert_eq!(&of, &out);
    }
}

#[test]
fn bridges_on_a_probability_map_need_evidence() {
    // two collinear roads whose ends are 8 road widths apart, as a probability map: the gap at
    // p = 0 (no evidence) or at p = 0.25 (below the hysteresis, but a faint road)
    let m = draw(&[([32.0, 0.0], [32.0, 10.0]), ([32.0, 53.0], [32.0, 63.0])], 5.0);
    let gap = draw(&[([32.0, 10.0], [32.0, 53.0])], 5.0);
    let run = |faint: f32, p: &CleanParams| {
        let prob: Vec<f32> = m
            .iter()
            .zip(&gap)
            .map(|(&r, &g)| {
                if r != 0 {
                    0.9
                } else if g != 0 {
                    faint
                } else {
                    0.0
                }
            })
            .collect();
        let mut out = vec![0u8; prob.len()];
        clean_into(Prob::F32(&prob), W, W, p, &ClassicParams::default(), &mut out).unwrap().bridges
    };
    let floor = CleanParams { bridge_evidence: 0.2, ..CleanParams::default() };
    // the chord runs from skeleton tip to skeleton tip, mostly over the gap: its mean is
    // a little above 0.25 over the faint road
    assert_eq!(run(0.25, &floor), 1);
    assert_eq!(run(0.0, &floor), 0);
    assert_eq!(run(0.0, &CleanParams { bridge_evidence: 0.0, ..floor }), 1);
    // a binary mask has no evidence to weigh: bridged whatever the floor
    assert_eq!(clean(&m, &floor).1.bridges, 1);
}
