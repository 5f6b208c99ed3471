//! PNG files (ISO/IEC 15948, RFC 2083): 8-bit RGB (colour type 2), no interlace, every scanline
//! with filter 0, the image data one zlib stream (RFC 1950) holding one deflate block with the
//! *fixed* Huffman codes (RFC 1951 §3.2.6, BTYPE = 01) whose only back-references are the two
//! a figure repeats most: the pixel before (distance 3) and the pixel above (distance one
//! scanline) — flat colour fills and repeated rows shrink 10–50×, the rest are literals.
//! [`zlib_stored`] (BTYPE = 00, no compression) is the plain alternative, kept for images too
//! wide for a back-reference to the row above (scanlines over 32 768 bytes).
//! Chunks carry their CRC-32 (ISO 3309 polynomial 0xEDB88320, reflected, as PNG §5.5 asks); the
//! zlib stream ends with the Adler-32 of the raw scanlines. Written here rather than taken from
//! a crate: the figures are flat colours and a few MB at most, and the format is this short.

use std::path::Path;

use crate::error::{Error, Result};

/// The 8 bytes every PNG file starts with.
pub const SIGNATURE: [u8; 8] = [0x89, b'P', b'N', b'G', 0x0d, 0x0a, 0x1a, 0x0a];

/// Largest payload of one stored deflate block, bytes.
const STORED_MAX: usize = 65_535;

/// CRC-32 table of the reflected polynomial 0xEDB88320 (PNG §5.5, zlib's `crc32`).
const fn crc_table() -> [u32; 256] {
    let mut t = [0u32; 256];
    let mut n = 0;
    while n < 256 {
        let mut c = n as u32;
        let mut k = 0;
        while k < 8 {
            c = if c & 1 != 0 { 0xedb8_8320 ^ (c >> 1) } else { c >> 1 };
            k += 1;
        }
        t[n] = c;
        n += 1;
    }
    t
}
const CRC_TABLE: [u32; 256] = crc_table();

/// Continue a CRC-32 over `bytes` (start with `crc = 0`).
pub fn crc32_update(crc: u32, bytes: &[u8]) -> u32 {
    let mut c = !crc;
    for &b in bytes {
        c = CRC_TABLE[((c ^ b as u32) & 0xff) as usize] ^ (c >> 8);
    }
    !c
}

/// CRC-32 of `bytes` (CRC32("IEND") = 0xAE426082, CRC32("123456789") = 0xCBF43926).
pub fn crc32(bytes: &[u8]) -> u32 {
    crc32_update(0, bytes)
}

/// Adler-32 of `bytes` (RFC 1950 §8.2; Adler32("Wikipedia") = 0x11E60398).
pub fn adler32(bytes: &[u8]) -> u32 {
    const MOD: u32 = 65_521;
    let (mut a, mut b) = (1u32, 0u32);
    // 5552 bytes keep b below 2³² before the reduction (zlib's NMAX).
    for chunk in bytes.chunks(5552) {
        for &x in chunk {
            a += x as u32;
            b += a;
        }
        a %= MOD;
        b %= MOD;
    }
    (b << 16) | a
}

/// A zlib stream of `raw` in stored deflate blocks: header 0x78 0x01 (deflate, 32 KiB window,
/// no dictionary, check bits), blocks of at most 65535 bytes (BFINAL on the last), Adler-32.
pub fn zlib_stored(raw: &[u8]) -> Vec<u8> {
    let blocks = raw.len().div_ceil(STORED_MAX).max(1);
    let mut out = Vec::with_capacity(raw.len() + 5 * blocks + 6);
    out.extend_from_slice(&[0x78, 0x01]);
    let mut chunks: Vec<&[u8]> = raw.chunks(STORED_MAX).collect();
    if chunks.is_empty() {
        chunks.push(&[]);
    }
    let last = chunks.len() - 1;
    for (k, c) in chunks.iter().enumerate() {
        out.push(u8::from(k == last));
        let len = c.len() as u16;
        out.extend_from_slice(&len.to_le_bytes());
        out.extend_from_slice(&(!len).to_le_bytes());
        out.extend_from_slice(c);
    }
    out.extend_from_slice(&adler32(raw).to_be_bytes());
    out
}

/// Deflate's bit stream: values LSB first, Huffman codes MSB first (RFC 1951 §3.1.1).
struct Bits {
    out: Vec<u8>,
    acc: u64,
    n: u32,
}

impl Bits {
    /// The low `len` bits of `v`, least significant first.
    fn put(&mut self, v: u32, len: u32) {
        self.acc |= (v as u64) << self.n;
        self.n += len;
        while self.n >= 8 {
            self.out.push(self.acc as u8);
            self.acc >>= 8;
            self.n -= 8;
        }
    }
    /// A Huffman code of `len` bits, most significant first.
    fn code(&mut self, code: u32, len: u32) {
        self.put(code.reverse_bits() >> (32 - len), len);
    }
    fn finish(mut self) -> Vec<u8> {
        if self.n > 0 {
            self.out.push(self.acc as u8);
        }
        self.out
    }
}

/// Match lengths: base of each length code 257.. and its extra bits (RFC 1951 §3.2.5).
const LEN_BASE: [u16; 29] =
    [3, 4, 5, 6, 7, 8, 9, 10, 11, 13, 15, 17, 19, 23, 27, 31, 35, 43, 51, 59, 67, 83, 99, 115, 131, 163, 195, 227, 258];
const LEN_EXTRA: [u8; 29] = [0, 0, 0, 0, 0, 0, 0, 0, 1, 1, 1, 1, 2, 2, 2, 2, 3, 3, 3, 3, 4, 4, 4, 4, 5, 5, 5, 5, 0];
/// Distances: base of each distance code and its extra bits.
const DIST_BASE: [u16; 30] = [
    1, 2, 3, 4, 5, 7, 9, 13, 17, 25, 33, 49, 65, 97, 129, 193, 257, 385, 513, 769, 1025, 1537, 2049, 3073, 4097, 6145,
    8193, 12289, 16385, 24577,
];
const DIST_EXTRA: [u8; 30] =
    [0, 0, 0, 0, 1, 1, 2, 2, 3, 3, 4, 4, 5, 5, 6, 6, 7, 7, 8, 8, 9, 9, 10, 10, 11, 11, 12, 12, 13, 13];

/// The fixed literal/length code of symbol `s` (RFC 1951 §3.2.6).
fn fixed_code(bits: &mut Bits, s: u32) {
    match s {
        0..=143 => bits.code(0x30 + s, 8),
        144..=255 => bits.code(0x190 + s - 144, 9),
        256..=279 => bits.code(s - 256, 7),
        _ => bits.code(0xC0 + s - 280, 8),
    }
}

/// Index of the last base ≤ `v`.
fn bucket(base: &[u16], v: usize) -> usize {
    base.iter().rposition(|&b| b as usize <= v).unwrap_or(0)
}

/// Longest deflate match length (RFC 1951: 258).
const MAX_MATCH: usize = 258;
/// Largest deflate distance (the 32 KiB window).
const MAX_DIST: usize = 32_768;

/// A zlib stream of `raw` in one fixed-Huffman deflate block whose back-references are taken
/// greedily at the distances `dists` (each ≤ 32 768): at each position the longest match
/// (3..=258 bytes) among them, else a literal.
pub fn zlib_fixed(raw: &[u8], dists: &[usize]) -> Vec<u8> {
    let mut bits = Bits { out: vec![0x78, 0x01], acc: 0, n: 0 };
    bits.put(1, 1); // BFINAL
    bits.put(1, 2); // BTYPE = 01, fixed codes
    let mut i = 0;
    while i < raw.len() {
        let mut best = (0, 0);
        for &d in dists {
            if d == 0 || d > i || d > MAX_DIST {
                continue;
            }
            let max = MAX_MATCH.min(raw.len() - i);
            let len = (0..max).take_while(|&k| raw[i + k] == raw[i + k - d]).count();
            if len > best.0 {
                best = (len, d);
            }
        }
        let (len, d) = best;
        if len >= 3 {
            let l = bucket(&LEN_BASE, len);
            fixed_code(&mut bits, 257 + l as u32);
            bits.put((len - LEN_BASE[l] as usize) as u32, LEN_EXTRA[l] as u32);
            let k = bucket(&DIST_BASE, d);
            bits.code(k as u32, 5);
            bits.put((d - DIST_BASE[k] as usize) as u32, DIST_EXTRA[k] as u32);
            i += len;
        } else {
            fixed_code(&mut bits, raw[i] as u32);
            i += 1;
        }
    }
    fixed_code(&mut bits, 256); // end of block
    let mut out = bits.finish();
    out.extend_from_slice(&adler32(raw).to_be_bytes());
    out
}

fn chunk(out: &mut Vec<u8>, kind: &[u8; 4], data: &[u8]) {
    out.extend_from_slice(&(data.len() as u32).to_be_bytes());
    let start = out.len();
    out.extend_from_slice(kind);
    out.extend_from_slice(data);
    let crc = crc32(&out[start..]);
    out.extend_from_slice(&crc.to_be_bytes());
}

/// The PNG file of a `width` × `height` RGB image, `rgb` row-major from the top row, 3 bytes per
/// pixel. Panics when `rgb` has the wrong length (a programming error, not user input).
pub fn encode_rgb(width: u32, height: u32, rgb: &[u8]) -> Vec<u8> {
    let row = width as usize * 3;
    assert_eq!(rgb.len(), row * height as usize, "encode_rgb: {width}×{height} needs {} bytes", row * height as usize);
    let mut raw = Vec::with_capacity((row + 1) * height as usize);
    for r in rgb.chunks_exact(row.max(1)).take(height as usize) {
        raw.push(0); // filter type 0 (None)
        raw.extend_from_slice(r);
    }
    let mut out = SIGNATURE.to_vec();
    let mut ihdr = Vec::with_capacity(13);
    ihdr.extend_from_slice(&width.to_be_bytes());
    ihdr.extend_from_slice(&height.to_be_bytes());
    // bit depth 8, colour type 2 (RGB), compression 0, filter 0, interlace 0
    ihdr.extend_from_slice(&[8, 2, 0, 0, 0]);
    chunk(&mut out, b"IHDR", &ihdr);
    let line = row + 1;
    let idat = if line <= MAX_DIST { zlib_fixed(&raw, &[3, line]) } else { zlib_stored(&raw) };
    chunk(&mut out, b"IDAT", &idat);
    chunk(&mut out, b"IEND", &[]);
    out
}

/// Write an RGB image as a PNG file at `path` (through a temporary file and a rename, so a
/// reader never sees half a picture).
pub fn write_rgb(path: &Path, width: u32, height: u32, rgb: &[u8]) -> Result<()> {
    let tmp = path.with_extension("png.tmp");
    std::fs::write(&tmp, encode_rgb(width, height, rgb)).map_err(|e| Error::io(&tmp, e))?;
    std::fs::rename(&tmp, path).map_err(|e| Error::io(path, e))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Check values from the specifications' own examples (PNG's IEND chunk CRC printed in every
    /// PNG file; the "123456789" check value of CRC-32/ISO-HDLC; Adler-32 of "Wikipedia").
    #[test]
    fn checksums_match_known_values() {
        assert_eq!(crc32(b"IEND"), 0xAE42_6082);
        assert_eq!(crc32(b"123456789"), 0xCBF4_3926);
        assert_eq!(crc32(b""), 0);
        assert_eq!(adler32(b"Wikipedia"), 0x11E6_0398);
        assert_eq!(adler32(b""), 1);
        // Split updates give the whole CRC.
        assert_eq!(crc32_update(crc32(b"1234"), b"56789"), 0xCBF4_3926);
    }

    /// The long-input Adler-32 (past zlib's NMAX reduction length) against the definition
    /// summed in u64 without reductions.
    #[test]
    fn adler_reduction_is_exact_on_long_input() {
        let v: Vec<u8> = (0..200_000u32).map(|i| (i * 7 + 3) as u8 | 0x80).collect();
        let (mut a, mut b) = (1u64, 0u64);
        for &x in &v {
            a += x as u64;
            b += a;
        }
        assert_eq!(adler32(&v), (((b % 65521) << 16) | (a % 65521)) as u32);
    }
}
