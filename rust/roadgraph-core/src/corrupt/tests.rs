//! Tests of the corruption (all modules).

use super::blur::conv_h;
use super::downsample::downsample;
use super::paint::{area_clear, centre, centre_scan, count_sum, paint_cut, paint_max, pick_road_cell, Soft};
use super::pipeline::{corrupt_one, Ctx, Scratch};
use super::*;
use proptest::prelude::*;

/// A 128 x 128 layout: a vertical road (7 px) and a horizontal side road (5 px).
fn layout() -> Vec<u8> {
    let (w, h) = (128, 128);
    let mut m = vec![0u8; w * h];
    for y in 0..h {
        for x in 0..w {
            if (60..67).contains(&x) || ((50..55).contains(&y) && x >= 63) {
                m[y * w + x] = 255;
            }
        }
    }
    m
}

fn medium() -> CorruptParams {
    CorruptParams {
        blur: 1.5,
        noise: 0.3,
        noise_scale: 6.0,
        distance: 0.5,
        gaps: 0.5,
        gap_length: 1.0,
        bulges: 0.5,
        bulge_size: 0.8,
        specks: 2.0,
        speck_size: 0.8,
        missing: 0.2,
        ..CorruptParams::NONE
    }
}

fn iou(a: &[u8], b: &[u8]) -> f64 {
    let i = a.iter().zip(b).filter(|(x, y)| **x != 0 && **y != 0).count();
    let u = a.iter().zip(b).filter(|(x, y)| **x != 0 || **y != 0).count();
    if u == 0 {
        1.0
    } else {
        i as f64 / u as f64
    }
}

#[test]
fn identity_when_no_strength() {
    let m = layout();
    let out = corrupt(&m, 128, 128, &CorruptParams::NONE, 3, 0, true).unwrap();
    assert!(out.iter().zip(&m).all(|(o, i)| *o == (*i != 0) as u8));
}

#[test]
fn deterministic_and_seeded() {
    let m = layout();
    let p = medium();
    let a = corrupt(&m, 128, 128, &p, 1, 0, true).unwrap();
    let b = corrupt(&m, 128, 128, &p, 1, 0, true).unwrap();
    let c = corrupt(&m, 128, 128, &p, 2, 0, true).unwrap();
    let d = corrupt(&m, 128, 128, &p, 1, 1, true).unwrap();
    assert_eq!(a, b);
    assert_ne!(a, c);
    assert_ne!(a, d);
    assert!(a.iter().all(|&v| v <= 1));
    let i = iou(&a, &m);
    assert!(i > 0.3 && i < 0.98, "iou {i}");
}

#[test]
fn batch_equals_single_and_thread_count_free() {
    let m = layout();
    let n = 37;
    let mut batch = Vec::new();
    for k in 0..n {
        // shift the layout so the images differ
        let mut s = vec![0u8; m.len()];
        for y in 0..128 {
            for x in 0..128 {
                s[y * 128 + x] = m[y * 128 + (x + k) % 128];
            }
        }
        batch.extend(s);
    }
    let p = medium();
    let run = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        let mut out = vec![0u8; batch.len()];
        pool.install(|| corrupt_batch_into(&batch, n, 128, 128, &p, 9, 100, true, &mut out)).unwrap();
        out
    };
    let (a, b) = (run(1), run(3));
    assert_eq!(a, b);
    let px = 128 * 128;
    for k in [0usize, 5, 36] {
        let one = corrupt(&batch[k * px..(k + 1) * px], 128, 128, &p, 9, 100 + k as u64, true).unwrap();
        assert_eq!(&one[..], &a[k * px..(k + 1) * px]);
    }
}

#[test]
fn soft_thresholds_to_binary() {
    let m = layout();
    let p = medium();
    let mut b = vec![0u8; m.len()];
    let mut s = vec![0f32; m.len()];
    corrupt_batch_into(&m, 1, 128, 128, &p, 4, 0, true, &mut b).unwrap();
    corrupt_batch_soft_into(&m, 1, 128, 128, &p, 4, 0, true, &mut s).unwrap();
    assert!(s.iter().all(|v| (0.0..=1.0).contains(v)));
    assert!(s.iter().zip(&b).all(|(s, b)| (*s >= 0.5) as u8 == *b));
    assert!(s.iter().any(|v| *v > 0.0 && *v < 1.0));
}

#[test]
fn degradation_grows_with_distance() {
    // many seeds: IoU of the top half worse than the bottom half.
    let m = layout();
    let p = CorruptParams { distance: 1.0, specks: 0.0, ..medium() };
    let (mut top, mut bottom) = (0.0, 0.0);
    for seed in 0..20 {
        let o = corrupt(&m, 128, 128, &p, seed, 0, true).unwrap();
        top += iou(&o[..64 * 128], &m[..64 * 128]);
        bottom += iou(&o[64 * 128..], &m[64 * 128..]);
    }
    assert!(top < bottom - 1.0, "top {top} bottom {bottom}");
    // without ego: about the same.
    let (mut top, mut bottom) = (0.0, 0.0);
    for seed in 0..20 {
        let o = corrupt(&m, 128, 128, &p, seed, 0, false).unwrap();
        top += iou(&o[..64 * 128], &m[..64 * 128]);
        bottom += iou(&o[64 * 128..], &m[64 * 128..]);
    }
    assert!((top - bottom).abs() < 2.0, "top {top} bottom {bottom}");
}

#[test]
fn components_do_what_they_say() {
    let m = layout();
    let road = m.iter().filter(|&&v| v != 0).count();
    let count = |p: &CorruptParams| {
        let o = corrupt(&m, 128, 128, p, 5, 0, false).unwrap();
        let on = o.iter().filter(|&&v| v != 0).count();
        let added = o.iter().zip(&m).filter(|(o, m)| **o != 0 && **m == 0).count();
        (on, added)
    };
    let base = CorruptParams { blur: 0.5, ..CorruptParams::NONE };
    let (on0, _) = count(&base);
    assert!((on0 as f64 - road as f64).abs() < 0.05 * road as f64);
    let (on, _) = count(&CorruptParams { gaps: 5.0, ..base });
    assert!(on < on0 - 50, "gaps remove road: {on} vs {on0}");
    let (on, added) = count(&CorruptParams { bulges: 5.0, ..base });
    assert!(on > on0 + 50 && added > 50, "bulges add road: {on} vs {on0}");
    let (_, added) = count(&CorruptParams { specks: 20.0, ..base });
    assert!(added > 50, "specks add road");
    let (on, _) = count(&CorruptParams { missing: 1.0, ..base });
    assert!(on < on0, "missing removes road");
    // an empty mask only gets specks
    let e = vec![0u8; 128 * 128];
    let o = corrupt(&e, 128, 128, &CorruptParams { specks: 0.0, ..medium() }, 1, 0, true).unwrap();
    assert!(o.iter().all(|&v| v == 0));
}

#[test]
fn bad_input_is_an_error() {
    let m = layout();
    let mut out = vec![0u8; m.len()];
    for (k, &(name, lo, hi)) in RANGES.iter().enumerate() {
        for bad in [f32::NAN, lo - 1.0, hi + 1.0] {
            let mut v = medium().values();
            v[k] = bad;
            let e = corrupt_batch_into(&m, 1, 128, 128, &CorruptParams::from_values(v), 0, 0, true, &mut out).unwrap_err();
            assert!(e.to_string().starts_with(name), "{e}");
        }
    }
    assert!(corrupt_batch_into(&m, 2, 128, 128, &medium(), 0, 0, true, &mut out).is_err());
    assert!(corrupt_batch_into(&m, 1, 128, 128, &medium(), 0, 0, true, &mut out[1..]).is_err());
    assert!(corrupt_batch_into(&[], 1, 0, 0, &medium(), 0, 0, true, &mut [0u8; 0]).is_err());
    assert!(corrupt_batch_into(&[], 0, 8, 8, &medium(), 0, 0, true, &mut [0u8; 0]).is_ok());
}

/// Run one image through the per-image code with or without the AVX2 build.
fn run_one<T: Pixel + Default>(m: &[u8], w: usize, h: usize, p: &CorruptParams, seed: u64, avx2: bool) -> Vec<T> {
    let mut ctx = Ctx::new(p, w, h, seed, true);
    ctx.avx2 &= avx2;
    // the portable run also computes the background (no span skipping): same result
    ctx.spans = avx2;
    let mut out = vec![T::default(); w * h];
    corrupt_one(&ctx, &mut Scratch::default(), m, &[], 3, &mut out);
    out
}

#[test]
fn avx2_build_and_span_skipping_equal_portable_full() {
    let m = layout();
    for (k, p) in [
        medium(),
        CorruptParams { blur: 4.0, noise: 2.0, missing: 1.0, ..medium() },
        CorruptParams { blur: 0.3, ..medium() },
        // 1-cell noise grid: the fields' gathers (coarser grids use permutes)
        CorruptParams { noise_scale: 2.0, specks: 20.0, bulges: 5.0, gaps: 3.0, ..medium() },
    ]
    .iter()
    .enumerate()
    {
        let (a, b) = (run_one::<u8>(&m, 128, 128, p, k as u64, true), run_one::<u8>(&m, 128, 128, p, k as u64, false));
        assert_eq!(a, b);
        let (a, b) = (run_one::<f32>(&m, 128, 128, p, k as u64, true), run_one::<f32>(&m, 128, 128, p, k as u64, false));
        assert!(a.iter().zip(&b).all(|(x, y)| x.to_bits() == y.to_bits()));
    }
    // odd and small sizes
    for (w, h) in [(33, 17), (31, 64), (1, 5), (2, 2), (97, 3)] {
        let img: Vec<u8> = (0..w * h).map(|i| ((i * 7919) % 13 < 4) as u8).collect();
        assert_eq!(run_one::<u8>(&img, w, h, &medium(), 1, true), run_one::<u8>(&img, w, h, &medium(), 1, false));
    }
}

#[test]
fn soft_output_at_any_alignment_equals_portable() {
    // the AVX2 upsampling streams 32-byte stores at shifted positions when a row starts 16
    // bytes past a 32-byte boundary: every start offset gives the portable values
    let m = layout();
    for (k, p) in [medium(), CorruptParams { blur: 0.0, ..medium() }].iter().enumerate() {
        for (w, h) in [(128usize, 128usize), (96, 40), (70, 33)] {
            let img: Vec<u8> =
                (0..h).flat_map(|y| (0..w).map(move |x| (x, y))).map(|(x, y)| m[(y % 128) * 128 + x % 128]).collect();
            let want = run_one::<f32>(&img, w, h, p, k as u64, false);
            let ctx = Ctx::new(p, w, h, k as u64, true);
            let mut buf = vec![0.0f32; w * h + 16];
            for off in 0..8 {
                let dst = &mut buf[off..off + w * h];
                corrupt_one(&ctx, &mut Scratch::default(), &img, &[], 3, dst);
                crate::raster::bits::fence();
                assert!(dst.iter().zip(&want).all(|(x, y)| x.to_bits() == y.to_bits()), "{w}x{h} at {off}");
            }
        }
    }
}

#[test]
fn road_statistics_match_a_byte_count() {
    for (w, h) in [(128usize, 128usize), (200, 30), (131, 9), (1, 7), (257, 5)] {
        let img: Vec<u8> = (0..w * h).map(|i| (((i * 2654435761usize) >> 7) % 5 < 2) as u8).collect();
        let (wl, hl) = (w.div_ceil(2), h.div_ceil(2));
        let mut sc = Scratch::default();
        sc.s.resize(wl * hl, 0.0);
        sc.road.resize(wl * hl, 0);
        sc.rowcount.resize(hl, 0);
        for avx in [false, true] {
            let (area, trans) = downsample(
                &img,
                w,
                h,
                wl,
                hl,
                &mut sc.s,
                &mut sc.road,
                &mut sc.rowcount,
                &mut sc.span,
                &mut sc.bits,
                avx && std::is_x86_feature_detected!("avx2"),
            );
            let road = &sc.road;
            let a2 = road.iter().filter(|&&v| v != 0).count();
            let mut t2 = 0;
            for i in 0..hl {
                for j in 0..wl {
                    t2 += (j + 1 < wl && road[i * wl + j] != road[i * wl + j + 1]) as usize;
                    t2 += (i + 1 < hl && road[i * wl + j] != road[(i + 1) * wl + j]) as usize;
                }
            }
            assert_eq!((area, trans), (a2, t2), "{w}x{h}");
        }
    }
}

#[test]
fn painting_only_the_reach_equals_the_whole_box() {
    let (wl, hl) = (40, 30);
    let mut rng = crate::rng::SplitMix64::for_sample(1, 2);
    for _ in 0..300 {
        let (x, y) = (rng.f32() * 50.0 - 5.0, rng.f32() * 40.0 - 5.0);
        let (r, aspect, ang) = (0.3 + 6.0 * rng.f32(), 1.0 + rng.f32(), rng.f32() * 3.2);
        let rot = (ang.cos(), ang.sin());
        let base: Vec<f32> = (0..wl * hl).map(|_| rng.f32() * 0.3).collect();
        let (mut a, mut span) = (base.clone(), vec![(wl, 0); hl]);
        paint_max(&mut Soft { s: &mut a, span: &mut span, wl, hl }, x, y, r, aspect, rot);
        let mut b = base.clone();
        let q = aspect.sqrt();
        for yy in 0..hl {
            for xx in 0..wl {
                let (dx, dy) = (xx as f32 - x, yy as f32 - y);
                let (u, v) = ((dx * rot.0 + dy * rot.1) * (1.0 / (r * q)), (dy * rot.0 - dx * rot.1) * (q / r));
                let v = (r * (1.0 - (u * u + v * v).sqrt()) + 0.5).clamp(0.0, 1.0);
                b[yy * wl + xx] = b[yy * wl + xx].max(v);
            }
        }
        assert_eq!(a, b);
        for yy in 0..hl {
            for xx in 0..wl {
                if a[yy * wl + xx] != base[yy * wl + xx] {
                    assert!(span[yy].0 <= xx && xx < span[yy].1);
                }
            }
        }
        let mut a = base.clone();
        paint_cut(&mut a, wl, hl, x, y, r);
        let mut b = base.clone();
        for yy in 0..hl {
            for xx in 0..wl {
                let (dx, dy) = (xx as f32 - x, yy as f32 - y);
                b[yy * wl + xx] *= ((dx * dx + dy * dy).sqrt() - r + 0.5).clamp(0.0, 1.0);
            }
        }
        assert_eq!(a, b);
    }
}

#[test]
fn count_sum_equals_the_bit_by_bit_sums() {
    // runs of set bits (the shortcut), scattered bits and both, across word boundaries
    let mut rng = crate::rng::SplitMix64::for_sample(5, 6);
    for case in 0..2000 {
        let row: Vec<u64> = (0..3)
            .map(|_| match case % 3 {
                0 => {
                    let (lo, len) = (rng.below(64) as u32, rng.below(65) as u32);
                    let ones = if len == 0 { 0 } else { u64::MAX >> (64 - len) };
                    ones << lo
                }
                1 => rng.next_u64(),
                _ => u64::MAX,
            })
            .collect();
        let a = rng.below(192) as usize;
        let b = a + rng.below((192 - a) as u64) as usize;
        let (mut c, mut s) = (0u64, 0u64);
        for i in a..=b {
            if row[i / 64] >> (i % 64) & 1 == 1 {
                c += 1;
                s += i as u64;
            }
        }
        assert_eq!(count_sum(&row, a, b), (c, s), "{row:x?} {a}..={b}");
    }
}

/// Random road bytes and their bit rows (as the downsampling makes them).
fn road_and_bits(wl: usize, hl: usize, density: u32, rng: &mut crate::rng::SplitMix64) -> (Vec<u8>, Vec<u64>) {
    let ww = wl.div_ceil(64);
    let road: Vec<u8> = (0..wl * hl).map(|_| (rng.below(100) < density as u64) as u8).collect();
    let mut bits = vec![0u64; ww * hl];
    for (c, &v) in road.iter().enumerate() {
        bits[(c / wl) * ww + (c % wl) / 64] |= (v as u64) << ((c % wl) % 64);
    }
    (road, bits)
}

#[test]
fn centre_and_clear_from_bits_equal_the_scans() {
    let mut rng = crate::rng::SplitMix64::for_sample(5, 6);
    for case in 0..400 {
        let (wl, hl) = (1 + rng.below(150) as usize, 1 + rng.below(90) as usize);
        let (road, bits) = road_and_bits(wl, hl, [3, 30, 70, 100][case % 4], &mut rng);
        let ww = wl.div_ceil(64);
        for _ in 0..20 {
            let (x, y) = (rng.below(wl as u64) as f32, rng.below(hl as u64) as f32);
            let r = 1.0 + rng.f32() * 40.0;
            let (a, b) = (centre(&road, &bits, ww, wl, hl, x, y, r), centre_scan(&road, wl, hl, x, y, r));
            assert_eq!((a.0.to_bits(), a.1.to_bits()), (b.0.to_bits(), b.1.to_bits()), "{wl}x{hl} at {x},{y} r {r}");
            // clear: any centre, also off the image
            let (x, y) = (rng.f32() * (wl as f32 + 20.0) - 10.0, rng.f32() * (hl as f32 + 20.0) - 10.0);
            let r = rng.f32() * 30.0;
            assert_eq!(area_clear(&bits, ww, wl, hl, x, y, r), area_clear_bytes(&road, wl, hl, x, y, r));
        }
    }
    // road cells picked from the bits: the r-th road byte
    for case in 0..200 {
        let (wl, hl) = (1 + rng.below(200) as usize, 1 + rng.below(40) as usize);
        let (road, bits) = road_and_bits(wl, hl, [1, 20, 90][case % 3], &mut rng);
        let rowcount: Vec<u32> = road.chunks(wl).map(|r| r.iter().map(|&v| v as u32).sum()).collect();
        let cells: Vec<usize> = (0..wl * hl).filter(|&c| road[c] != 0).collect();
        if cells.is_empty() {
            continue;
        }
        for _ in 0..20 {
            let mut r2 = rng.clone();
            let c = pick_road_cell(&mut rng, &bits, wl.div_ceil(64), &rowcount, wl, cells.len());
            assert_eq!(c, cells[r2.below(cells.len() as u64) as usize]);
        }
    }
    // sums past 2^24 (a wide image, a large radius): the scan itself
    let (wl, hl) = (7000, 90);
    let (road, bits) = road_and_bits(wl, hl, 100, &mut rng);
    for x in [6900.0f32, 6950.3, 3000.0] {
        let (a, b) = (centre(&road, &bits, wl.div_ceil(64), wl, hl, x, 45.0, 44.0), centre_scan(&road, wl, hl, x, 45.0, 44.0));
        assert_eq!((a.0.to_bits(), a.1.to_bits()), (b.0.to_bits(), b.1.to_bits()));
    }
}

/// The byte-scanning form of `area_clear` (as it was before bit rows).
fn area_clear_bytes(road: &[u8], wl: usize, hl: usize, x: f32, y: f32, r: f32) -> bool {
    let Some((_, _, y0, y1)) = super::paint::bbox(wl, hl, x, y, r) else { return true };
    for yy in y0..=y1 {
        let dy = yy as f32 - y;
        let half = (r * r - dy * dy).max(0.0).sqrt();
        let (xa, xb) = ((x - half).ceil().max(0.0), (x + half).floor().min((wl - 1) as f32));
        if xa <= xb && road[yy * wl + xa as usize..=yy * wl + xb as usize].iter().any(|&v| v != 0) {
            return false;
        }
    }
    true
}

#[test]
fn horizontal_blur_equals_the_clamped_sum() {
    let mut rng = crate::rng::SplitMix64::for_sample(7, 8);
    for _ in 0..300 {
        let n = 1 + rng.below(80) as usize;
        let src: Vec<f32> = (0..n).map(|_| rng.f32()).collect();
        let (c0, c1) = {
            let a = rng.below(n as u64 + 1) as usize;
            let b = rng.below(n as u64 + 1) as usize;
            (a.min(b), a.max(b))
        };
        let k: [f32; 5] = std::array::from_fn(|_| rng.f32());
        let mut out = vec![-1.0f32; n];
        conv_h::<5>(&k, &src, &mut out, c0, c1);
        for j in 0..n {
            if (c0..c1).contains(&j) {
                let mut acc = 0.0f32;
                for (q, &kq) in k.iter().enumerate() {
                    acc += kq * src[(j + q).saturating_sub(2).min(n - 1)];
                }
                assert_eq!(out[j].to_bits(), acc.to_bits());
            } else {
                assert_eq!(out[j], -1.0);
            }
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]
    #[test]
    fn any_size_any_params(w in 1usize..70, h in 1usize..70, seed in any::<u64>(), density in 0.0f64..1.0,
                           v in proptest::array::uniform17(0.0f32..1.0), ego in any::<bool>()) {
        let mut s = seed | 1;
        let img: Vec<u8> = (0..w * h).map(|_| { s ^= s << 13; s ^= s >> 7; s ^= s << 17; ((s % 1000) as f64 / 1000.0 < density) as u8 * 200 }).collect();
        let mut vals = [0f32; N_PARAMS];
        for (k, &(_, lo, hi)) in RANGES.iter().enumerate() {
            vals[k] = lo + v[k] * (hi - lo);
        }
        let p = CorruptParams::from_values(vals);
        let mut b = vec![9u8; w * h];
        let mut f = vec![9f32; w * h];
        corrupt_batch_into(&img, 1, w, h, &p, seed, 0, ego, &mut b).unwrap();
        corrupt_batch_soft_into(&img, 1, w, h, &p, seed, 0, ego, &mut f).unwrap();
        prop_assert!(b.iter().all(|&x| x <= 1));
        prop_assert!(f.iter().all(|x| (0.0..=1.0).contains(x)));
        prop_assert!(f.iter().zip(&b).all(|(f, b)| (*f >= 0.5) as u8 == *b));
    }
}
