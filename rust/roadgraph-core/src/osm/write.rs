//! Writing patches to a dataset folder fast: 1-bit grayscale PNGs and graph JSON files, in
//! parallel (rayon). Callers write into a temporary folder renamed into place when complete
//! (see `roadgraph.data.osm_export`), so files are written directly.

use super::patch::Patch;
use crate::{Error, Graph, Result};
use rayon::prelude::*;
use std::io::Write;
use std::path::Path;

fn chunk(out: &mut Vec<u8>, kind: &[u8; 4], data: &[u8]) {
    out.extend_from_slice(&(data.len() as u32).to_be_bytes());
    let start = out.len();
    out.extend_from_slice(kind);
    out.extend_from_slice(data);
    let crc = crc32fast::hash(&out[start..]);
    out.extend_from_slice(&crc.to_be_bytes());
}

/// Encode a `width` x `height` row-major mask (nonzero = white) as a 1-bit grayscale PNG.
pub fn encode_png_1bit(img: &[u8], width: u32, height: u32) -> Result<Vec<u8>> {
    if width == 0 || height == 0 || img.len() != width as usize * height as usize {
        return Err(Error::arg("image", format!("{} bytes do not hold {width} x {height} pixels", img.len())));
    }
    let w = width as usize;
    let stride = w.div_ceil(8);
    let mut raw = vec![0u8; (stride + 1) * height as usize];
    for (y, row) in img.chunks_exact(w).enumerate() {
        let dst = &mut raw[y * (stride + 1) + 1..(y + 1) * (stride + 1)];
        for (x, &v) in row.iter().enumerate() {
            if v != 0 {
                dst[x >> 3] |= 0x80 >> (x & 7);
            }
        }
    }
    let mut z = flate2::write::ZlibEncoder::new(Vec::with_capacity(raw.len() / 4), flate2::Compression::new(6));
    z.write_all(&raw)?;
    let idat = z.finish()?;
    let mut out = Vec::with_capacity(idat.len() + 64);
    out.extend_from_slice(b"\x89PNG\r\n\x1a\n");
    let mut ihdr = Vec::with_capacity(13);
    ihdr.extend_from_slice(&width.to_be_bytes());
    ihdr.extend_from_slice(&height.to_be_bytes());
    ihdr.extend_from_slice(&[1, 0, 0, 0, 0]); // bit depth 1, grayscale, deflate, filter 0, no interlace
    chunk(&mut out, b"IHDR", &ihdr);
    chunk(&mut out, b"IDAT", &idat);
    chunk(&mut out, b"IEND", &[]);
    Ok(out)
}

fn push_f32(s: &mut String, v: f32) {
    use std::fmt::Write as _;
    let v = v as f64;
    let start = s.len();
    let _ = write!(s, "{v}");
    if !s[start..].contains(['.', 'e', 'E', 'N', 'i']) {
        s.push_str(".0");
    }
}

/// The project's graph JSON: `{"width": W, "height": H, "nodes": [[x, y], ...], "edges": [[i, j], ...]}`.
pub fn graph_json(g: &Graph) -> String {
    use std::fmt::Write as _;
    let mut s = String::with_capacity(64 + 40 * g.nodes.len() + 12 * g.edges.len());
    let _ = write!(s, "{{\"width\": {}, \"height\": {}, \"nodes\": [", g.width, g.height);
    for (k, p) in g.nodes.iter().enumerate() {
        if k > 0 {
            s.push_str(", ");
        }
        s.push('[');
        push_f32(&mut s, p[0]);
        s.push_str(", ");
        push_f32(&mut s, p[1]);
        s.push(']');
    }
    s.push_str("], \"edges\": [");
    for (k, e) in g.edges.iter().enumerate() {
        if k > 0 {
            s.push_str(", ");
        }
        let _ = write!(s, "[{}, {}]", e[0], e[1]);
    }
    s.push_str("]}");
    s
}

fn write_file(path: &Path, bytes: &[u8]) -> Result<()> {
    std::fs::write(path, bytes).map_err(|e| Error::Io(std::io::Error::new(e.kind(), format!("{}: {e}", path.display()))))
}

/// Write `DIR/NAME.png` and `DIR/NAME.json` for each patch (names given without extension), in
/// parallel. The folder must exist; existing files are replaced.
pub fn write_patch_files(dir: &Path, names: &[String], patches: &[Patch], size: u32) -> Result<()> {
    if names.len() != patches.len() {
        return Err(Error::arg("names", format!("{} names for {} patches", names.len(), patches.len())));
    }
    names.par_iter().zip(patches.par_iter()).try_for_each(|(name, p)| {
        let png = encode_png_1bit(&p.image, size, size)?;
        write_file(&dir.join(format!("{name}.png")), &png)?;
        write_file(&dir.join(format!("{name}.json")), graph_json(&p.graph).as_bytes())
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn png_header_and_json() {
        let mut img = vec![0u8; 13 * 5];
        img[3] = 255;
        let png = encode_png_1bit(&img, 13, 5).unwrap();
        assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n");
        assert_eq!(&png[12..16], b"IHDR");
        assert_eq!(u32::from_be_bytes(png[16..20].try_into().unwrap()), 13);
        assert!(encode_png_1bit(&img, 12, 5).is_err());
        let g = Graph { nodes: vec![[1.0, 2.5], [127.0, 0.1]], edges: vec![[0, 1]], width: 128, height: 128 };
        let j = graph_json(&g);
        assert!(j.starts_with("{\"width\": 128, \"height\": 128, \"nodes\": [[1.0, 2.5], [127.0, 0.10000000149011612]]"), "{j}");
        assert!(j.ends_with("\"edges\": [[0, 1]]}"));
    }
}
