//! Arrays larger than one storage binding, bound as several windows of one buffer.
//!
//! An adapter caps each storage binding (`max_storage_buffer_binding_size`: 128 MiB on
//! lavapipe and on WebGPU's defaults) far below its largest buffer (`max_buffer_size`: 2 GiB on
//! lavapipe). A split array stays one `wgpu::Buffer` (copies, snapshots and checkpoints see it
//! whole) and is bound as `k` windows of [`window_bytes`] each: the WGSL global `name` is window
//! 0, `name_w1` … `name_w{k-1}` the next ones (bind group 1). Kernels never index a split array
//! directly; they call the accessors `name_get(i)` / `name_set(i, v)` of the module's
//! generated block ([`accessors`]), which pick the window `i / E` and the element `i % E`
//! (E elements per window). With one window (the array fits one binding) the accessors index
//! the global directly and the module binds nothing in group 1: small scenes run the code they
//! ran before. The kernel files hold the one-window block between the markers
//! [`BEGIN`] and [`END`] (what the shader registry and the device-free naga test see); a
//! backend replaces it with [`accessors`] for its scene's window counts ([`specialise`]).
//!
//! The window choice changes no arithmetic: same case and adapter limits → same bits.

use crate::error::{Error, Result};

/// Every window is a multiple of this many bytes: 256 (the largest storage-offset alignment
/// WebGPU allows) and the element sizes of the split arrays (48-byte histories and pair
/// outputs, 64-byte wall histories) all divide it.
pub const WINDOW_QUANTUM: u64 = 768;

/// First line of the generated accessor block in a kernel file.
pub const BEGIN: &str = "// split-array accessors: begin (generated, crate::gpu::window)";
/// Last line of the generated accessor block.
pub const END: &str = "// split-array accessors: end";

/// One split array of a kernel module: the WGSL global, its element type, element bytes, its
/// head (the first `vec4<f32>` member: `name_head(i)` loads only it) and the number of windows
/// it is bound as (1: not split). Its access is `read_write`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Split {
    pub name: &'static str,
    pub ty: &'static str,
    /// Bytes of one element (the Rust struct's size).
    pub elem: u64,
    pub head: &'static str,
    pub windows: u32,
}

/// Bytes of one window on an adapter with `limits`: the largest multiple of
/// [`WINDOW_QUANTUM`] within one storage binding (and within one buffer).
pub fn window_bytes(limits: &wgpu::Limits) -> u64 {
    let limit = limits.max_storage_buffer_binding_size.min(limits.max_buffer_size);
    (limit / WINDOW_QUANTUM).max(1) * WINDOW_QUANTUM
}

/// Windows an array of `bytes` needs with windows of `window` bytes (at least 1).
pub fn windows_for(bytes: u64, window: u64) -> u32 {
    bytes.div_ceil(window.max(1)).max(1) as u32
}

/// The byte range (offset, size) of window `k` of a buffer of `buffer_bytes` split in windows
/// of `window` bytes; `windows` = 1 binds the whole buffer.
pub fn window_range(buffer_bytes: u64, window: u64, windows: u32, k: u32) -> (u64, u64) {
    if windows <= 1 {
        return (0, buffer_bytes);
    }
    let off = k as u64 * window;
    (off, window.min(buffer_bytes - off))
}

/// The WGSL global name of window `k` of `name` (window 0 is `name` itself).
pub fn window_name(name: &str, k: u32) -> String {
    if k == 0 {
        name.to_string()
    } else {
        format!("{name}_w{k}")
    }
}

/// `name` = `base` or `base_w<k>`: the window index, else None.
pub fn parse_window(name: &str, base: &str) -> Option<u32> {
    if name == base {
        return Some(0);
    }
    name.strip_prefix(base)?.strip_prefix("_w")?.parse().ok()
}

/// The accessor block (between [`BEGIN`] and [`END`], both included) for `splits`, windows of
/// `window` bytes: `name_get(i)`, `name_head(i)` (the head member alone: 16 bytes read where a
/// kernel needs only that) and `name_set(i, v)`. Group-1 bindings are numbered in the order of
/// `splits`.
pub fn accessors(splits: &[Split], window: u64) -> String {
    let mut s = String::new();
    s.push_str(BEGIN);
    s.push('\n');
    let mut binding = 0u32;
    for sp in splits {
        let (n, t) = (sp.name, sp.ty);
        let hd = sp.head;
        if sp.windows <= 1 {
            s.push_str(&format!("fn {n}_get(k: u32) -> {t} {{\n    return {n}[k];\n}}\n"));
            s.push_str(&format!("fn {n}_head(k: u32) -> vec4<f32> {{\n    return {n}[k].{hd};\n}}\n"));
            s.push_str(&format!("fn {n}_set(k: u32, v: {t}) {{\n    {n}[k] = v;\n}}\n"));
            continue;
        }
        let per = window / sp.elem;
        s.push_str(&format!("// `{n}`: {} windows of {per} elements\n", sp.windows));
        for k in 1..sp.windows {
            s.push_str(&format!(
                "@group(1) @binding({binding}) var<storage, read_write> {}: array<{t}>;\n",
                window_name(n, k)
            ));
            binding += 1;
        }
        let pick = |body: &dyn Fn(&str) -> String| {
            let mut b = format!("    let w = k / {per}u;\n    let o = k - w * {per}u;\n");
            for k in 1..sp.windows {
                b.push_str(&format!("    if (w == {k}u) {{\n        {}\n    }}\n", body(&window_name(n, k))));
            }
            b.push_str(&format!("    {}\n", body(n)));
            b
        };
        s.push_str(&format!("fn {n}_get(k: u32) -> {t} {{\n{}}}\n", pick(&|g| format!("return {g}[o];"))));
        s.push_str(&format!("fn {n}_head(k: u32) -> vec4<f32> {{\n{}}}\n", pick(&|g| format!("return {g}[o].{hd};"))));
        s.push_str(&format!(
            "fn {n}_set(k: u32, v: {t}) {{\n{}}}\n",
            pick(&|g| format!("{g}[o] = v;{}", if g == n { "" } else { "\n        return;" }))
        ));
    }
    s.push_str(END);
    s
}

/// `src` with its accessor block replaced by the one for `splits` (error when the block or
/// its markers are missing: the file must hold the one-window block).
pub fn specialise(name: &str, src: &str, splits: &[Split], window: u64) -> Result<String> {
    let (a, rest) = src
        .split_once(BEGIN)
        .ok_or_else(|| Error::Gpu(format!("{name}: no `{BEGIN}` line (split-array accessors)")))?;
    let (_, b) = rest.split_once(END).ok_or_else(|| Error::Gpu(format!("{name}: no `{END}` line")))?;
    Ok(format!("{a}{}{b}", accessors(splits, window)))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn windows_cover_the_buffer_exactly() {
        let w = 3 * WINDOW_QUANTUM;
        let bytes = 7 * WINDOW_QUANTUM + 48;
        let k = windows_for(bytes, w);
        assert_eq!(k, 3);
        let ranges: Vec<(u64, u64)> = (0..k).map(|i| window_range(bytes, w, k, i)).collect();
        assert_eq!(ranges[0], (0, w));
        // Contiguous, no overlap, ending at the buffer's end.
        for p in ranges.windows(2) {
            assert_eq!(p[0].0 + p[0].1, p[1].0);
        }
        assert_eq!(ranges[2].0 + ranges[2].1, bytes);
        assert_eq!(window_range(bytes, w, 1, 0), (0, bytes));
        assert_eq!(parse_window("hist_w3", "hist"), Some(3));
        assert_eq!(parse_window("hist", "hist"), Some(0));
        assert_eq!(parse_window("hist_new", "hist"), None);
    }

    #[test]
    fn lavapipe_window_holds_whole_elements() {
        let limits = wgpu::Limits { max_storage_buffer_binding_size: 128 << 20, ..Default::default() };
        let w = window_bytes(&limits);
        assert!(w <= 128 << 20 && w.is_multiple_of(48) && w.is_multiple_of(64) && w.is_multiple_of(256));
    }
}
