//! # Checkpoints: a run's whole state in one file, to resume it bit for bit
//!
//! A run with `output.checkpoint_every` = T s writes `checkpoints/checkpoint_<step>.cdk` in
//! its output directory at the first stop at or past every multiple of T (and when it is
//! interrupted); the newest two are kept. `cdema run --resume DIR` ([`newest`]) reads the
//! newest valid one (an unreadable or corrupt newest one is reported and the older one taken),
//! refuses one written for another case, crate version or backend ([`Header::check`]), and
//! continues the run: the same bytes in every output file as a run that was never stopped.
//!
//! ## Writing ([`write_atomic`])
//! The file is written to `checkpoint_<step>.cdk.tmp`, fsync'd, renamed over its final name,
//! and the directory fsync'd (the rename itself is durable); then all but the newest [`KEEP`]
//! are removed. A crash at any point leaves the previous checkpoints whole.
//!
//! ## Format (little-endian binary; version [`FORMAT_VERSION`])
//! | bytes | what |
//! |---|---|
//! | 8 | magic `CDEMACKP` |
//! | 4 | format version (u32) |
//! | 8 | payload length n (u64) |
//! | n | payload |
//! | 8 | FNV-1a 64 hash of the payload (u64): a torn or altered file is refused |
//!
//! The payload is a sequence of [`Enc`] items: u32/u64/f64 as their 4/8 little-endian bytes
//! (f64 and f32 bit-exact), bool as one byte, strings and byte blobs as a u64 length and the
//! bytes, arrays of plain structs as a u64 element count, the element size (u32) and their raw
//! bytes ([`Enc::pods`]). It starts with the [`Header`] (crate version, case identity, backend,
//! kind, clock, the run's length), then the driver's state (rows and frames counted, the next
//! frame and checkpoint times, the append-only files' lengths, wall time so far), then the
//! stepper's ([`crate::sim::Stepper::save`]: the backend's arrays or device buffers, the
//! records' running sums). Each section starts with a tag string ([`Enc::tag`]) so a reader out
//! of step says where.

use std::fs::{self, File};
use std::io::Write;
use std::path::{Path, PathBuf};

use bytemuck::Pod;

use crate::error::{Error, Result};

/// Version of the payload layout; a checkpoint of another version is refused. 2: the GPU
/// coupled step keeps `alpha_old` and `rho_p_old` where version 1 kept `rho_old` (the fill of
/// a relabelled cell, docs/COUPLING.md), and the CPU DEM's pair results are an empty array.
/// 3: the fluid's water in and out through the grid's sides since t = 0 (`CpuFluid::
/// boundary_flux`, also the GPU's host mirror) follows its speed bound; before, a resumed open
/// run counted them from zero again. 4: the coupled step's fluid parts of the partial faces
/// (`coupling.partial_faces = "fluid_part"`; CPU: after its exchange state, GPU: `u_part` among
/// the coupling buffers). 5: the bodies' excess mass beyond the grid's open sides (CPU: `outside`
/// after the last fractions; GPU: `BodyExchange` 48 → 80 bytes). 6: the DEM record's largest
/// dissipated energy and its step (`blowup.dissipation_drop`), after the energy scale.
pub const FORMAT_VERSION: u32 = 6;
/// First bytes of every checkpoint file.
pub const MAGIC: &[u8; 8] = b"CDEMACKP";
/// Folder of the checkpoints inside a run's output directory.
pub const CHECKPOINT_DIR: &str = "checkpoints";
/// Checkpoints kept (the newest ones).
pub const KEEP: usize = 2;
/// File name extension.
pub const EXT: &str = "cdk";

/// FNV-1a, 64 bits: the case identity and the payload check (not cryptographic: it catches
/// torn writes and edits, not forgery).
pub fn fnv1a(bytes: &[u8]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for &b in bytes {
        h ^= b as u64;
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    h
}

/// The identity of a case file's text: FNV-1a of its canonical JSON (keys sorted, no
/// whitespace) without `output.checkpoint_every` (how often to checkpoint changes no result).
/// Text that is not JSON hashes as it is.
pub fn case_identity(text: &str) -> u64 {
    match serde_json::from_str::<serde_json::Value>(text) {
        Ok(mut v) => {
            if let Some(o) = v.get_mut("output").and_then(|o| o.as_object_mut()) {
                o.remove("checkpoint_every");
            }
            fnv1a(v.to_string().as_bytes())
        }
        Err(_) => fnv1a(text.as_bytes()),
    }
}

/// Payload writer (see the module doc for the encoding).
#[derive(Default)]
pub struct Enc {
    buf: Vec<u8>,
}

impl Enc {
    pub fn new() -> Enc {
        Enc::default()
    }
    pub fn into_bytes(self) -> Vec<u8> {
        self.buf
    }
    pub fn len(&self) -> usize {
        self.buf.len()
    }
    pub fn is_empty(&self) -> bool {
        self.buf.is_empty()
    }
    pub fn u8(&mut self, x: u8) {
        self.buf.push(x);
    }
    pub fn bool(&mut self, x: bool) {
        self.u8(x as u8);
    }
    pub fn u32(&mut self, x: u32) {
        self.buf.extend_from_slice(&x.to_le_bytes());
    }
    pub fn u64(&mut self, x: u64) {
        self.buf.extend_from_slice(&x.to_le_bytes());
    }
    pub fn f64(&mut self, x: f64) {
        self.buf.extend_from_slice(&x.to_le_bytes());
    }
    pub fn opt_f64(&mut self, x: Option<f64>) {
        self.bool(x.is_some());
        self.f64(x.unwrap_or(0.0));
    }
    pub fn opt_u64(&mut self, x: Option<u64>) {
        self.bool(x.is_some());
        self.u64(x.unwrap_or(0));
    }
    pub fn bytes(&mut self, b: &[u8]) {
        self.u64(b.len() as u64);
        self.buf.extend_from_slice(b);
    }
    pub fn str(&mut self, s: &str) {
        self.bytes(s.as_bytes());
    }
    /// A section tag (checked by [`Dec::tag`]).
    pub fn tag(&mut self, s: &str) {
        self.str(s);
    }
    /// Plain structs (`#[repr(C)]` Pod): count, element size, raw bytes.
    pub fn pods<T: Pod>(&mut self, v: &[T]) {
        self.u64(v.len() as u64);
        self.u32(std::mem::size_of::<T>() as u32);
        self.buf.extend_from_slice(bytemuck::cast_slice(v));
    }
    pub fn f64s(&mut self, v: &[f64]) {
        self.pods(v);
    }
}

/// Payload reader; every error names the checkpoint file.
pub struct Dec<'a> {
    buf: &'a [u8],
    pos: usize,
    file: &'a Path,
}

impl<'a> Dec<'a> {
    pub fn new(buf: &'a [u8], file: &'a Path) -> Dec<'a> {
        Dec { buf, pos: 0, file }
    }
    /// The error of a checkpoint that does not read as this cdema writes it.
    pub fn corrupt(&self, what: impl std::fmt::Display) -> Error {
        Error::case(
            self.file,
            "checkpoint",
            format!(
                "{what} at byte {} of the payload (the file is damaged or not from this cdema; \
                 resume from another checkpoint or start the run again)",
                self.pos
            ),
        )
    }
    fn take(&mut self, n: usize) -> Result<&'a [u8]> {
        if self.buf.len() - self.pos < n {
            return Err(self.corrupt(format!("{n} bytes expected, {} left", self.buf.len() - self.pos)));
        }
        let s = &self.buf[self.pos..self.pos + n];
        self.pos += n;
        Ok(s)
    }
    pub fn u8(&mut self) -> Result<u8> {
        Ok(self.take(1)?[0])
    }
    pub fn bool(&mut self) -> Result<bool> {
        match self.u8()? {
            0 => Ok(false),
            1 => Ok(true),
            b => Err(self.corrupt(format!("bool byte {b}"))),
        }
    }
    pub fn u32(&mut self) -> Result<u32> {
        Ok(u32::from_le_bytes(self.take(4)?.try_into().expect("4 bytes")))
    }
    pub fn u64(&mut self) -> Result<u64> {
        Ok(u64::from_le_bytes(self.take(8)?.try_into().expect("8 bytes")))
    }
    pub fn f64(&mut self) -> Result<f64> {
        Ok(f64::from_le_bytes(self.take(8)?.try_into().expect("8 bytes")))
    }
    pub fn opt_f64(&mut self) -> Result<Option<f64>> {
        let some = self.bool()?;
        let x = self.f64()?;
        Ok(some.then_some(x))
    }
    pub fn opt_u64(&mut self) -> Result<Option<u64>> {
        let some = self.bool()?;
        let x = self.u64()?;
        Ok(some.then_some(x))
    }
    pub fn usize(&mut self) -> Result<usize> {
        let n = self.u64()?;
        usize::try_from(n).map_err(|_| self.corrupt(format!("length {n}")))
    }
    pub fn bytes(&mut self) -> Result<Vec<u8>> {
        let n = self.usize()?;
        Ok(self.take(n)?.to_vec())
    }
    pub fn str(&mut self) -> Result<String> {
        let b = self.bytes()?;
        String::from_utf8(b).map_err(|_| self.corrupt("a string that is not UTF-8"))
    }
    /// Check the next section tag is `want`.
    pub fn tag(&mut self, want: &str) -> Result<()> {
        let got = self.str()?;
        if got != want {
            return Err(self.corrupt(format!("section `{want}` expected, found `{got}`")));
        }
        Ok(())
    }
    pub fn pods<T: Pod>(&mut self) -> Result<Vec<T>> {
        let n = self.usize()?;
        let size = self.u32()? as usize;
        if size != std::mem::size_of::<T>() {
            return Err(
                self.corrupt(format!("elements of {size} bytes where {} are expected", std::mem::size_of::<T>()))
            );
        }
        let bytes = n.checked_mul(size).ok_or_else(|| self.corrupt(format!("{n} elements")))?;
        Ok(bytemuck::pod_collect_to_vec(self.take(bytes)?))
    }
    /// [`Self::pods`] into `v`, which must already have the stored length (the same case
    /// sizes its arrays the same).
    pub fn pods_into<T: Pod>(&mut self, v: &mut Vec<T>, what: &str) -> Result<()> {
        let got: Vec<T> = self.pods()?;
        if got.len() != v.len() {
            return Err(self.corrupt(format!("`{what}` has {} elements where this case has {}", got.len(), v.len())));
        }
        *v = got;
        Ok(())
    }
    pub fn f64s(&mut self) -> Result<Vec<f64>> {
        self.pods()
    }
    /// Everything read?
    pub fn finish(&self) -> Result<()> {
        if self.pos != self.buf.len() {
            return Err(self.corrupt(format!("{} bytes left over", self.buf.len() - self.pos)));
        }
        Ok(())
    }
}

/// What a checkpoint says about itself: who wrote it, for which case and backend, where the
/// run was, and how long it was asked to be.
#[derive(Clone, Debug, PartialEq)]
pub struct Header {
    /// The crate version that wrote it (`CARGO_PKG_VERSION`).
    pub crate_version: String,
    /// [`case_identity`] of the case file.
    pub case_hash: u64,
    /// The case file as given, and its name.
    pub case_path: String,
    pub case_name: String,
    /// "cpu" or "gpu", and the adapter (informative).
    pub backend: String,
    pub adapter: String,
    /// "dem", "water" or "coupled".
    pub kind: String,
    /// Steps done and simulated time, s.
    pub step: u64,
    pub time: f64,
    /// The run's length: 0 the case's, 1 steps (`value` = N), 2 until (`value` = T bits).
    pub length: (u8, u64),
    /// Frames were on.
    pub write_frames: bool,
}

impl Header {
    pub fn save(&self, e: &mut Enc) {
        e.tag("header");
        e.str(&self.crate_version);
        e.u64(self.case_hash);
        e.str(&self.case_path);
        e.str(&self.case_name);
        e.str(&self.backend);
        e.str(&self.adapter);
        e.str(&self.kind);
        e.u64(self.step);
        e.f64(self.time);
        e.u8(self.length.0);
        e.u64(self.length.1);
        e.bool(self.write_frames);
    }
    pub fn load(d: &mut Dec) -> Result<Header> {
        d.tag("header")?;
        Ok(Header {
            crate_version: d.str()?,
            case_hash: d.u64()?,
            case_path: d.str()?,
            case_name: d.str()?,
            backend: d.str()?,
            adapter: d.str()?,
            kind: d.str()?,
            step: d.u64()?,
            time: d.f64()?,
            length: (d.u8()?, d.u64()?),
            write_frames: d.bool()?,
        })
    }
    /// Refuse a checkpoint (at `file`) written by another crate version, for another case
    /// (`case_hash` of the case file this run loaded, at `case_path`) or on another backend.
    pub fn check(&self, file: &Path, case_hash: u64, case_path: &Path, backend: &str) -> Result<()> {
        let fix = "resume with the case file, cdema version and --backend that wrote it, or start a new \
                   run (without --resume, or with another --out directory)";
        if self.crate_version != env!("CARGO_PKG_VERSION") {
            return Err(Error::case(
                file,
                "checkpoint.crate_version",
                format!("written by cdema {}, this is cdema {}; {fix}", self.crate_version, env!("CARGO_PKG_VERSION")),
            ));
        }
        if self.case_hash != case_hash {
            return Err(Error::case(
                file,
                "checkpoint.case",
                format!(
                    "written for another case (`{}`, identity {:016x}) than {} (identity {case_hash:016x}: the \
                     case file changed or is another one); {fix}",
                    self.case_path,
                    self.case_hash,
                    case_path.display()
                ),
            ));
        }
        if self.backend != backend {
            return Err(Error::case(
                file,
                "checkpoint.backend",
                format!(
                    "written on the {} backend ({}), this run is on the {backend} backend; {fix}",
                    self.backend, self.adapter
                ),
            ));
        }
        Ok(())
    }
}

/// The file name of the checkpoint at `step`.
pub fn file_name(step: u64) -> String {
    format!("checkpoint_{step:012}.{EXT}")
}

/// `payload` framed (magic, version, length, hash) into `dir/checkpoint_<step>.cdk`, written
/// atomically (module doc); then all but the newest [`KEEP`] checkpoints of `dir` removed.
/// Returns the file's path.
pub fn write_atomic(dir: &Path, step: u64, payload: &[u8]) -> Result<PathBuf> {
    fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
    let path = dir.join(file_name(step));
    let tmp = dir.join(format!("{}.tmp", file_name(step)));
    {
        let mut f = File::create(&tmp).map_err(|e| Error::io(&tmp, e))?;
        let mut head = Vec::with_capacity(20);
        head.extend_from_slice(MAGIC);
        head.extend_from_slice(&FORMAT_VERSION.to_le_bytes());
        head.extend_from_slice(&(payload.len() as u64).to_le_bytes());
        f.write_all(&head)
            .and_then(|_| f.write_all(payload))
            .and_then(|_| f.write_all(&fnv1a(payload).to_le_bytes()))
            .and_then(|_| f.sync_all())
            .map_err(|e| Error::io(&tmp, e))?;
    }
    fs::rename(&tmp, &path).map_err(|e| Error::io(&path, e))?;
    sync_dir(dir)?;
    let all = list(dir)?;
    for (_, old) in all.iter().skip(KEEP) {
        fs::remove_file(old).map_err(|e| Error::io(old, e))?;
    }
    Ok(path)
}

/// fsync a directory (its entries: a rename in it is on disk after this). A no-op where
/// directories cannot be opened as files (Windows).
fn sync_dir(dir: &Path) -> Result<()> {
    if cfg!(unix) {
        File::open(dir).and_then(|d| d.sync_all()).map_err(|e| Error::io(dir, e))?;
    }
    Ok(())
}

/// The checkpoints in `dir`, newest (highest step) first: (step, path). Temporary files and
/// other names are ignored.
pub fn list(dir: &Path) -> Result<Vec<(u64, PathBuf)>> {
    let mut out = Vec::new();
    let rd = match fs::read_dir(dir) {
        Ok(rd) => rd,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(out),
        Err(e) => return Err(Error::io(dir, e)),
    };
    for entry in rd {
        let entry = entry.map_err(|e| Error::io(dir, e))?;
        let name = entry.file_name();
        let Some(name) = name.to_str() else { continue };
        let step = name
            .strip_prefix("checkpoint_")
            .and_then(|s| s.strip_suffix(&format!(".{EXT}")))
            .and_then(|s| s.parse::<u64>().ok());
        if let Some(step) = step {
            out.push((step, entry.path()));
        }
    }
    out.sort_by_key(|x| std::cmp::Reverse(x.0));
    Ok(out)
}

/// The payload of the checkpoint at `path`, its frame checked (magic, version, length, hash).
pub fn read(path: &Path) -> Result<Vec<u8>> {
    let bytes = fs::read(path).map_err(|e| Error::io(path, e))?;
    let bad = |what: String| {
        Error::case(path, "checkpoint", format!("{what}; resume from another checkpoint or start the run again"))
    };
    if bytes.len() < 28 || &bytes[..8] != MAGIC {
        return Err(bad("not a cdema checkpoint (no CDEMACKP header)".into()));
    }
    let version = u32::from_le_bytes(bytes[8..12].try_into().expect("4 bytes"));
    if version != FORMAT_VERSION {
        return Err(bad(format!(
            "checkpoint format version {version}, this cdema reads version {FORMAT_VERSION} (written by another \
             cdema version)"
        )));
    }
    let n = u64::from_le_bytes(bytes[12..20].try_into().expect("8 bytes"));
    if bytes.len() as u64 != 28 + n {
        return Err(bad(format!("truncated or damaged: {} bytes where the header says {}", bytes.len(), 28 + n)));
    }
    let payload = &bytes[20..20 + n as usize];
    let stored = u64::from_le_bytes(bytes[20 + n as usize..].try_into().expect("8 bytes"));
    if fnv1a(payload) != stored {
        return Err(bad("damaged: the payload's hash does not match".into()));
    }
    Ok(payload.to_vec())
}

/// The newest readable checkpoint of `dir`: (path, payload), and a note for each newer one
/// that was skipped because it is damaged (the caller prints them). No checkpoint at all is an
/// error naming the folder.
pub fn newest(dir: &Path) -> Result<(PathBuf, Vec<u8>, Vec<String>)> {
    let all = list(dir)?;
    if all.is_empty() {
        return Err(Error::case(
            dir,
            "checkpoint",
            format!(
                "no checkpoint (checkpoint_<step>.{EXT}) in this folder: resume takes the run's output directory \
                 of a run with output.checkpoint_every set (its checkpoints are in `{CHECKPOINT_DIR}/`)"
            ),
        ));
    }
    let mut notes = Vec::new();
    let mut last_err = None;
    for (_, path) in &all {
        match read(path) {
            Ok(p) => return Ok((path.clone(), p, notes)),
            Err(e) => {
                notes.push(format!("warning: skipping {e}; trying the older checkpoint"));
                last_err = Some(e);
            }
        }
    }
    Err(last_err.expect("at least one checkpoint was tried"))
}

/// A frame list (time s, file) into `e`.
pub fn save_frames(e: &mut Enc, v: &[(f64, String)]) {
    e.u64(v.len() as u64);
    for (t, f) in v {
        e.f64(*t);
        e.str(f);
    }
}

/// A frame list back from [`save_frames`].
pub fn load_frames(d: &mut Dec) -> Result<Vec<(f64, String)>> {
    let n = d.usize()?;
    let mut v = Vec::with_capacity(n.min(1 << 20));
    for _ in 0..n {
        v.push((d.f64()?, d.str()?));
    }
    Ok(v)
}

/// Device buffers into `e`: each one's whole contents, named so that a reader out of step says
/// which. One copy, submit and map per buffer, each through its own staging buffer, freed
/// after it (never one of all together: each buffer already fits the adapter's limits).
pub fn save_buffers(
    e: &mut Enc,
    device: &wgpu::Device,
    queue: &wgpu::Queue,
    list: &[(&str, &wgpu::Buffer)],
) -> Result<()> {
    for (name, b) in list {
        let bytes = crate::gpu::util::read_buffer(device, queue, b, 0, b.size())?;
        e.str(name);
        e.bytes(&bytes);
    }
    Ok(())
}

/// Device buffers back from `d` (written by [`save_buffers`] for the same list: names and
/// sizes are checked).
pub fn load_buffers(d: &mut Dec, queue: &wgpu::Queue, list: &[(&str, &wgpu::Buffer)]) -> Result<()> {
    for (name, b) in list {
        d.tag(name)?;
        let bytes = d.bytes()?;
        if bytes.len() as u64 != b.size() {
            return Err(d.corrupt(format!(
                "buffer `{name}` of {} bytes where this case has {}",
                bytes.len(),
                b.size()
            )));
        }
        queue.write_buffer(b, 0, &bytes);
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trip_is_bit_exact() {
        let mut e = Enc::new();
        e.tag("t");
        e.f64(-0.0);
        e.f64(f64::from_bits(0x7ff8_0000_0000_0123));
        e.pods(&[1.5f32, f32::MIN_POSITIVE / 2.0]);
        e.opt_u64(None);
        e.str("é");
        let b = e.into_bytes();
        let p = Path::new("x.cdk");
        let mut d = Dec::new(&b, p);
        d.tag("t").unwrap();
        assert_eq!(d.f64().unwrap().to_bits(), (-0.0f64).to_bits());
        assert_eq!(d.f64().unwrap().to_bits(), 0x7ff8_0000_0000_0123);
        let v: Vec<f32> = d.pods().unwrap();
        assert_eq!(
            v.iter().map(|x| x.to_bits()).collect::<Vec<_>>(),
            [1.5f32.to_bits(), (f32::MIN_POSITIVE / 2.0).to_bits()]
        );
        assert_eq!(d.opt_u64().unwrap(), None);
        assert_eq!(d.str().unwrap(), "é");
        d.finish().unwrap();
        // Reading past the end or the wrong tag is an error naming the file.
        let mut d = Dec::new(&b, p);
        let err = d.tag("other").unwrap_err().to_string();
        assert!(err.starts_with("x.cdk: checkpoint:") && err.contains("`other` expected"), "{err}");
    }

    #[test]
    fn identity_ignores_layout_and_checkpoint_cadence() {
        let a = r#"{"name": "a", "output": {"series_every": 2, "checkpoint_every": 0.1}}"#;
        let b = "{\"output\":{\"series_every\":2},\n \"name\":\"a\"}";
        let c = r#"{"name": "a", "output": {"series_every": 3}}"#;
        assert_eq!(case_identity(a), case_identity(b));
        assert_ne!(case_identity(a), case_identity(c));
    }

    #[test]
    fn atomic_write_keeps_two_and_falls_back_past_damage() {
        let dir = std::env::temp_dir().join(format!("cdema_ckpt_unit_{}", std::process::id()));
        let _ = fs::remove_dir_all(&dir);
        for step in [10u64, 20, 30] {
            write_atomic(&dir, step, format!("payload {step}").as_bytes()).unwrap();
        }
        let l = list(&dir).unwrap();
        assert_eq!(l.iter().map(|x| x.0).collect::<Vec<_>>(), [30, 20]);
        let (p, payload, notes) = newest(&dir).unwrap();
        assert!(p.ends_with(file_name(30)) && payload == b"payload 30" && notes.is_empty());
        // Flip one payload byte of the newest: it is skipped with a note, the older one read.
        let mut bytes = fs::read(&l[0].1).unwrap();
        bytes[22] ^= 1;
        fs::write(&l[0].1, bytes).unwrap();
        let (p, payload, notes) = newest(&dir).unwrap();
        assert!(p.ends_with(file_name(20)) && payload == b"payload 20", "{p:?}");
        assert_eq!(notes.len(), 1);
        assert!(notes[0].contains("hash does not match"), "{}", notes[0]);
        fs::remove_dir_all(&dir).unwrap();
    }
}
