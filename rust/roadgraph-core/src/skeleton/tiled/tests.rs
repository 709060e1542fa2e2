use super::*;
use crate::raster::draw_graph;
use crate::skeleton::parse_map_mask as parse_mask;

/// A map of thick roads: shallow diagonals, a junction at `(jx, jy)`, a ring, a wide square.
fn road_map(w: usize, h: usize, jx: f32, jy: f32, width: f32) -> Vec<u8> {
    let mut g = Graph::new(w as u32, h as u32);
    let pts = [
        [0.0, jy - 3.0],
        [w as f32 - 1.0, jy + 4.0], // shallow road along a seam row
        [jx, 0.0],
        [jx + 2.0, h as f32 - 1.0], // crossing it at the junction
        [5.0, 5.0],
        [w as f32 - 10.0, h as f32 * 0.4], // a long diagonal
        [w as f32 * 0.2, h as f32 * 0.8],
        [w as f32 * 0.35, h as f32 * 0.65],
        [w as f32 * 0.5, h as f32 * 0.8],
        [w as f32 * 0.35, h as f32 * 0.95],
    ];
    g.nodes.extend_from_slice(&pts);
    g.edges.extend_from_slice(&[[0, 1], [2, 3], [4, 5], [6, 7], [7, 8], [8, 9], [9, 6]]);
    let mut m = draw_graph(&g, width).unwrap();
    // a wide plaza (many thinning iterations) on a seam
    for y in (jy as usize).saturating_sub(14)..(jy as usize + 14).min(h) {
        for x in (w * 3 / 4)..(w * 3 / 4 + 30).min(w) {
            m[y * w + x] = 1;
        }
    }
    m
}

fn noise(w: usize, h: usize, seed: u64, density: u64) -> Vec<u8> {
    let mut x = seed | 1;
    (0..w * h)
        .map(|_| {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            ((x % 100) < density) as u8
        })
        .collect()
}

/// Tiles `tile` x `tile` with windows `o` px wider, from the whole mask.
fn by_tiles(m: &[u8], w: usize, h: usize, tile: usize, o: usize) -> Vec<PieceSkeleton> {
    let mut out = Vec::new();
    for y0 in (0..h).step_by(tile) {
        for x0 in (0..w).step_by(tile) {
            let c = [x0, y0, (x0 + tile).min(w), (y0 + tile).min(h)];
            let win = [c[0].saturating_sub(o), c[1].saturating_sub(o), (c[2] + o).min(w), (c[3] + o).min(h)];
            let mut buf = Vec::new();
            for y in win[1]..win[3] {
                buf.extend_from_slice(&m[y * w + win[0]..y * w + win[2]]);
            }
            out.push(thin_piece(&buf, win, c, w, h).unwrap());
        }
    }
    out
}

#[test]
fn strips_equal_the_whole_map_parse() {
    let (w, h) = (300, 260);
    let p = ClassicParams::default();
    for (jy, width) in [(128.0, 7.0), (64.0, 9.0), (100.0, 5.0)] {
        let m = road_map(w, h, 150.0, jy, width);
        let whole = parse_mask(&m, w, h, &p).unwrap();
        assert!(whole.nodes.len() > 8, "{whole:?}");
        for rows in [1, 7, 32, 64, 128, 1000] {
            assert_eq!(parse_mask_by_strips(&m, w, h, rows, &p).unwrap(), whole, "rows {rows}, jy {jy}");
        }
    }
}

#[test]
fn tiles_equal_the_whole_map_parse_in_any_order() {
    let (w, h) = (300, 260);
    let p = ClassicParams::default();
    let m = road_map(w, h, 128.0, 128.0, 7.0); // the junction on a tile corner
    let whole = parse_mask(&m, w, h, &p).unwrap();
    for tile in [37, 64, 128] {
        let mut pieces = by_tiles(&m, w, h, tile, 80);
        assert_eq!(parse_pieces(w, h, &pieces, &p).unwrap(), whole, "tile {tile}");
        pieces.reverse();
        assert_eq!(parse_pieces(w, h, &pieces, &p).unwrap(), whole, "tile {tile}, reversed");
    }
}

#[test]
fn odd_window_origins_are_padded() {
    let (w, h) = (120, 90);
    let m = road_map(w, h, 61.0, 45.0, 6.0);
    let p = ClassicParams::default();
    let whole = parse_mask(&m, w, h, &p).unwrap();
    let pieces = by_tiles(&m, w, h, 33, 61); // odd core and window origins
    assert!(pieces.iter().any(|pc| pc.core[0] % 2 == 1));
    assert_eq!(parse_pieces(w, h, &pieces, &p).unwrap(), whole);
}

#[test]
fn too_small_an_overlap_is_refused() {
    let (w, h) = (200, 160);
    let m = road_map(w, h, 100.0, 64.0, 9.0);
    let p = ClassicParams::default();
    let pieces = by_tiles(&m, w, h, 64, 4);
    let e = parse_pieces(w, h, &pieces, &p).unwrap_err().to_string();
    assert!(e.contains("overlap") && e.contains("wider window"), "{e}");
}

#[test]
fn cores_must_cover_the_map_once() {
    let (w, h) = (64, 64);
    let m = road_map(w, h, 30.0, 30.0, 5.0);
    let p = ClassicParams::default();
    let mut pieces = by_tiles(&m, w, h, 32, 64);
    let last = pieces.pop().unwrap();
    assert!(parse_pieces(w, h, &pieces, &p).unwrap_err().to_string().contains("no core covers"));
    pieces.push(last.clone());
    pieces.push(last);
    assert!(parse_pieces(w, h, &pieces, &p).unwrap_err().to_string().contains("overlap at"));
    let mut bad = by_tiles(&m, w, h, 32, 64);
    bad[1].pixels.reverse();
    assert!(parse_pieces(w, h, &bad, &p).is_err());
    let mut bad = by_tiles(&m, w, h, 32, 64);
    bad[0].top.pop();
    assert!(parse_pieces(w, h, &bad, &p).unwrap_err().to_string().contains("border line"));
    assert!(parse_pieces(w, h, &[], &p).is_err());
    // bad rectangles and buffers
    assert!(thin_piece(&m, [0, 0, 64, 64], [0, 0, 65, 64], 64, 64).is_err());
    assert!(thin_piece(&m, [0, 0, 64, 64], [10, 10, 10, 20], 64, 64).is_err());
    assert!(thin_piece(&m[1..], [0, 0, 64, 64], [0, 0, 64, 64], 64, 64).is_err());
    assert!(thin_piece(&m, [0, 0, 64, 64], [0, 0, 64, 64], 32, 64).is_err());
    assert!(parse_mask_by_strips(&m, w, h, 0, &p).is_err());
    assert!(parse_mask_by_strips(&m[1..], w, h, 8, &p).is_err());
}

#[test]
fn empty_and_full_maps() {
    let p = ClassicParams::default();
    for m in [vec![0u8; 50 * 40], vec![1u8; 50 * 40]] {
        assert_eq!(parse_mask_by_strips(&m, 50, 40, 6, &p).unwrap(), parse_mask(&m, 50, 40, &p).unwrap());
    }
}

#[test]
fn required_overlap_is_even_and_four_per_iteration() {
    assert_eq!(required_overlap(0), 0);
    assert_eq!(required_overlap(3), 12);
    assert_eq!(required_overlap(10) % 2, 0);
    // no overflow on nonsense counts (a piece from elsewhere): refused, not a panic
    assert!(required_overlap(usize::MAX) >= usize::MAX - 1);
    let mut pc = thin_piece(&[1u8; 64], [0, 0, 8, 8], [0, 0, 8, 4], 8, 16).unwrap();
    pc.iterations = usize::MAX;
    pc.overlap = 4;
    let rest = thin_piece(&[1u8; 128], [0, 0, 8, 16], [0, 4, 8, 16], 8, 16).unwrap();
    let e = parse_pieces(8, 16, &[pc, rest], &ClassicParams::default()).unwrap_err().to_string();
    assert!(e.contains("wider window"), "{e}");
}

use proptest::prelude::*;

proptest! {
    #![proptest_config(ProptestConfig { cases: 48, ..ProptestConfig::default() })]
    /// Any mask (noise of any density, which exercises every trace case: clumps, rings,
    /// isolated pixels), any strip height or tile size: the by-pieces parse is the
    /// whole-map parse, node for node.
    #[test]
    fn pieces_equal_whole_on_any_mask(
        w in 2usize..70, h in 2usize..70, seed in any::<u64>(), density in 0u64..100,
        rows in 1usize..40, tile in 3usize..40,
    ) {
        let m = noise(w, h, seed, density);
        let p = ClassicParams::default();
        let whole = parse_mask(&m, w, h, &p).unwrap();
        prop_assert_eq!(&parse_mask_by_strips(&m, w, h, rows, &p).unwrap(), &whole);
        let pieces = by_tiles(&m, w, h, tile, 72);
        prop_assert_eq!(&parse_pieces(w, h, &pieces, &p).unwrap(), &whole);
    }
}

#[test]
fn independent_of_the_thread_count() {
    let (w, h) = (300, 260);
    let m = road_map(w, h, 150.0, 128.0, 7.0);
    let p = ClassicParams::default();
    let many = parse_mask_by_strips(&m, w, h, 16, &p).unwrap();
    let one = rayon::ThreadPoolBuilder::new().num_threads(1).build().unwrap();
    assert_eq!(one.install(|| parse_mask_by_strips(&m, w, h, 16, &p)).unwrap(), many);
}
