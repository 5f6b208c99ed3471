//! wgpu helpers shared by all GPU parts: compiling kernel modules (inside an error scope that
//! names the file), compute entry points with explicit bind-group layouts reflected from the
//! shader (built once), buffer creation and readback, the 2-D dispatch split for more than
//! 65535 workgroups, and timestamp-query pass timing.

use std::collections::BTreeMap;

use wgpu::util::DeviceExt;

use super::shaders;
use crate::error::{Error, Result};

/// A compiled kernel module with naga's view of it (for reflection).
pub struct CompiledModule {
    /// `shaders/<path>` of the main file, for messages.
    pub name: String,
    pub module: wgpu::ShaderModule,
    pub naga: naga::Module,
    pub info: naga::valid::ModuleInfo,
}

/// Pop an error scope and turn an error into ours, naming `what`.
pub fn pop_scope(scope: wgpu::ErrorScopeGuard, what: &str) -> Result<()> {
    match pollster::block_on(scope.pop()) {
        None => Ok(()),
        Some(e) => Err(Error::Gpu(format!("{what}: {e}"))),
    }
}

/// Validate `src` with naga, then create the wgpu module inside a validation error scope.
pub fn compile_source(device: &wgpu::Device, name: &str, src: &str) -> Result<CompiledModule> {
    let (naga_module, info) = shaders::validate(name, src)?;
    let scope = device.push_error_scope(wgpu::ErrorFilter::Validation);
    let module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
        label: Some(name),
        source: wgpu::ShaderSource::Wgsl(src.into()),
    });
    pop_scope(scope, name)?;
    Ok(CompiledModule { name: name.to_string(), module, naga: naga_module, info })
}

/// One compute entry point: its pipeline and its bind groups, built once. The bind-group
/// layouts hold exactly the bindings the entry point uses (reflected with naga), so each entry
/// stays inside the 8-storage-buffers-per-stage default and binds nothing it does not touch.
pub struct Entry {
    /// `file_stem.entry` (e.g. `contact.forces`), the pass label.
    pub label: String,
    pipeline: wgpu::ComputePipeline,
    groups: Vec<wgpu::BindGroup>,
}

/// A binding an entry point uses: (group, binding, global name, type).
type Use = (u32, u32, String, wgpu::BufferBindingType);

fn uses(m: &CompiledModule, entry: &str) -> Result<Vec<Use>> {
    bindings(&m.name, &m.naga, &m.info, entry)
}

/// The buffer bindings entry point `entry` of a validated module uses: (group, binding, global
/// name, type). Device-free (naga reflection only); `name` labels the error.
pub fn bindings(
    name: &str,
    module: &naga::Module,
    info: &naga::valid::ModuleInfo,
    entry: &str,
) -> Result<Vec<(u32, u32, String, wgpu::BufferBindingType)>> {
    let idx = module
        .entry_points
        .iter()
        .position(|e| e.name == entry)
        .ok_or_else(|| Error::Gpu(format!("{name}: no entry point `{entry}`")))?;
    let fi = info.get_entry_point(idx);
    let mut out = Vec::new();
    for (h, var) in module.global_variables.iter() {
        if fi[h].is_empty() {
            continue;
        }
        let Some(rb) = &var.binding else { continue };
        let ty = match var.space {
            naga::AddressSpace::Uniform => wgpu::BufferBindingType::Uniform,
            naga::AddressSpace::Storage { access } => wgpu::BufferBindingType::Storage {
                read_only: !access.contains(naga::StorageAccess::STORE),
            },
            _ => continue,
        };
        let name = var.name.clone().unwrap_or_default();
        out.push((rb.group, rb.binding, name, ty));
    }
    Ok(out)
}

impl Entry {
    /// Build the pipeline of `entry` in `m` and its bind groups; `buffer(name)` gives the
    /// buffer bound to the WGSL global `name`.
    pub fn new<'a>(
        device: &wgpu::Device,
        m: &CompiledModule,
        entry: &str,
        buffer: &dyn Fn(&str) -> Option<&'a wgpu::Buffer>,
    ) -> Result<Entry> {
        Entry::with_bindings(device, m, entry, &|name| buffer(name).map(|b| b.as_entire_buffer_binding()))
    }

    /// As [`Entry::new`], with `binding(name)` giving the buffer range bound to the WGSL global
    /// `name` (the windows of a split array, `crate::gpu::window`).
    pub fn with_bindings<'a>(
        device: &wgpu::Device,
        m: &CompiledModule,
        entry: &str,
        binding: &dyn Fn(&str) -> Option<wgpu::BufferBinding<'a>>,
    ) -> Result<Entry> {
        let stem = m.name.rsplit('/').next().unwrap_or(&m.name).trim_end_matches(".wgsl");
        let label = format!("{stem}.{entry}");
        let scope = device.push_error_scope(wgpu::ErrorFilter::Validation);
        let mut by_group: BTreeMap<u32, Vec<(u32, String, wgpu::BufferBindingType)>> =
            BTreeMap::new();
        for (g, b, name, ty) in uses(m, entry)? {
            by_group.entry(g).or_default().push((b, name, ty));
        }
        let n_groups = by_group.keys().next_back().map(|g| g + 1).unwrap_or(0);
        let mut layouts = Vec::new();
        let mut groups = Vec::new();
        for g in 0..n_groups {
            let list = by_group.remove(&g).unwrap_or_default();
            let entries: Vec<wgpu::BindGroupLayoutEntry> = list
                .iter()
                .map(|(b, _, ty)| wgpu::BindGroupLayoutEntry {
                    binding: *b,
                    visibility: wgpu::ShaderStages::COMPUTE,
                    ty: wgpu::BindingType::Buffer {
                        ty: *ty,
                        has_dynamic_offset: false,
                        min_binding_size: None,
                    },
                    count: None,
                })
                .collect();
            let layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
                label: Some(&label),
                entries: &entries,
            });
            let mut res = Vec::new();
            for (b, name, _) in &list {
                let buf = binding(name).ok_or_else(|| {
                    Error::Gpu(format!("{label}: no buffer for the shader's `{name}`"))
                })?;
                res.push(wgpu::BindGroupEntry { binding: *b, resource: wgpu::BindingResource::Buffer(buf) });
            }
            groups.push(device.create_bind_group(&wgpu::BindGroupDescriptor {
                label: Some(&label),
                layout: &layout,
                entries: &res,
            }));
            layouts.push(layout);
        }
        let refs: Vec<Option<&wgpu::BindGroupLayout>> = layouts.iter().map(Some).collect();
        let pl = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some(&label),
            bind_group_layouts: &refs,
            immediate_size: 0,
        });
        let pipeline = device.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
            label: Some(&label),
            layout: Some(&pl),
            module: &m.module,
            entry_point: Some(entry),
            compilation_options: Default::default(),
            cache: None,
        });
        pop_scope(scope, &label)?;
        Ok(Entry { label, pipeline, groups })
    }

    fn bind(&self, pass: &mut wgpu::ComputePass<'_>) {
        pass.set_pipeline(&self.pipeline);
        for (g, bg) in self.groups.iter().enumerate() {
            pass.set_bind_group(g as u32, bg, &[]);
        }
    }

    /// Direct dispatch of `groups` workgroups.
    pub fn dispatch(&self, pass: &mut wgpu::ComputePass<'_>, groups: [u32; 3]) {
        if groups.contains(&0) {
            return;
        }
        self.bind(pass);
        pass.dispatch_workgroups(groups[0], groups[1], groups[2]);
    }

    /// Indirect dispatch: the workgroup counts are read from `args` at byte `offset`.
    pub fn dispatch_indirect(&self, pass: &mut wgpu::ComputePass<'_>, args: &wgpu::Buffer, offset: u64) {
        self.bind(pass);
        pass.dispatch_workgroups_indirect(args, offset);
    }
}

/// Workgroups for `n` items of `wg` threads, split over y when x would exceed `max_dim`
/// (kernels use `linear_index` = gid.x + gid.y · nwg.x · WG and bound-check it).
pub fn groups_2d(n: u64, wg: u32, max_dim: u32) -> [u32; 3] {
    let groups = n.div_ceil(wg as u64);
    if groups == 0 {
        return [0, 1, 1];
    }
    let max_dim = max_dim.max(1) as u64;
    if groups <= max_dim {
        return [groups as u32, 1, 1];
    }
    let y = groups.div_ceil(max_dim);
    let x = groups.div_ceil(y);
    [x as u32, y as u32, 1]
}

/// Storage usage every simulation buffer gets (copies in and out for uploads and snapshots).
pub const STORAGE: wgpu::BufferUsages = wgpu::BufferUsages::STORAGE
    .union(wgpu::BufferUsages::COPY_SRC)
    .union(wgpu::BufferUsages::COPY_DST);

/// Smallest buffer created: every struct an array binding holds fits (an empty array still
/// binds a buffer at least one element long).
pub const MIN_BUFFER: u64 = 256;

/// Zero-filled buffer of `bytes` (at least MIN_BUFFER).
pub fn buffer(device: &wgpu::Device, label: &str, bytes: u64, usage: wgpu::BufferUsages) -> wgpu::Buffer {
    device.create_buffer(&wgpu::BufferDescriptor {
        label: Some(label),
        size: bytes.max(MIN_BUFFER).next_multiple_of(4),
        usage,
        mapped_at_creation: false,
    })
}

/// Buffer initialised with `data` (zero-padded to at least MIN_BUFFER bytes).
pub fn buffer_init(device: &wgpu::Device, label: &str, data: &[u8], usage: wgpu::BufferUsages) -> wgpu::Buffer {
    let mut bytes = data.to_vec();
    let len = bytes.len().max(MIN_BUFFER as usize).next_multiple_of(4);
    bytes.resize(len, 0);
    device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
        label: Some(label),
        contents: &bytes,
        usage,
    })
}

/// Block until the device is idle.
pub fn wait(device: &wgpu::Device) -> Result<()> {
    device
        .poll(wgpu::PollType::wait_indefinitely())
        .map(|_| ())
        .map_err(|e| Error::Gpu(format!("device poll: {e}")))
}

/// Map a MAP_READ buffer (after its copies were submitted) and return `len` bytes.
pub fn map_read(device: &wgpu::Device, buf: &wgpu::Buffer, len: u64) -> Result<Vec<u8>> {
    let slice = buf.slice(..len.max(4).next_multiple_of(4));
    let (tx, rx) = std::sync::mpsc::channel();
    slice.map_async(wgpu::MapMode::Read, move |r| {
        let _ = tx.send(r);
    });
    wait(device)?;
    rx.recv()
        .map_err(|_| Error::Gpu("buffer map callback dropped".into()))?
        .map_err(|e| Error::Gpu(format!("buffer map: {e}")))?;
    let out = {
        let view = slice.get_mapped_range().map_err(|e| Error::Gpu(format!("mapped range: {e}")))?;
        view[..len as usize].to_vec()
    };
    buf.unmap();
    Ok(out)
}

/// Read `len` bytes of `src` from `offset` (one copy, one submit, one wait).
pub fn read_buffer(
    device: &wgpu::Device,
    queue: &wgpu::Queue,
    src: &wgpu::Buffer,
    offset: u64,
    len: u64,
) -> Result<Vec<u8>> {
    let n = len.max(4).next_multiple_of(4);
    let staging = buffer(device, "readback", n, wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST);
    let mut enc = device.create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some("readback") });
    enc.copy_buffer_to_buffer(src, offset, &staging, 0, n);
    queue.submit([enc.finish()]);
    map_read(device, &staging, len)
}

/// Read a whole buffer as `T`s (`count` of them).
pub fn read_pod<T: bytemuck::Pod>(
    device: &wgpu::Device,
    queue: &wgpu::Queue,
    src: &wgpu::Buffer,
    count: usize,
) -> Result<Vec<T>> {
    if count == 0 {
        return Ok(Vec::new());
    }
    let bytes = read_buffer(device, queue, src, 0, (count * std::mem::size_of::<T>()) as u64)?;
    Ok(bytemuck::pod_collect_to_vec(&bytes))
}

/// Per-pass GPU time from timestamp queries: each labelled pass gets a begin/end pair in a
/// query set; `resolve` copies the ticks of the used pairs into a buffer the caller reads
/// back with its status, `accumulate` adds them to per-label totals.
pub struct PassTimer {
    query_set: Option<wgpu::QuerySet>,
    resolve_buf: Option<wgpu::Buffer>,
    capacity: u32,
    used: Vec<usize>,
    labels: Vec<String>,
    totals: Vec<f64>,
    period_ns: f64,
}

impl PassTimer {
    /// `pairs`: begin/end pairs per resolve; disabled (all no-ops) when `enabled` is false.
    pub fn new(device: &wgpu::Device, queue: &wgpu::Queue, enabled: bool, pairs: u32) -> PassTimer {
        let pairs = pairs.clamp(1, wgpu::QUERY_SET_MAX_QUERIES / 2);
        let (query_set, resolve_buf) = if enabled {
            let qs = device.create_query_set(&wgpu::QuerySetDescriptor {
                label: Some("pass timestamps"),
                ty: wgpu::QueryType::Timestamp,
                count: pairs * 2,
            });
            let rb = buffer(
                device,
                "timestamp resolve",
                pairs as u64 * 16,
                wgpu::BufferUsages::QUERY_RESOLVE | wgpu::BufferUsages::COPY_SRC,
            );
            (Some(qs), Some(rb))
        } else {
            (None, None)
        };
        PassTimer {
            query_set,
            resolve_buf,
            capacity: pairs,
            used: Vec::new(),
            labels: Vec::new(),
            totals: Vec::new(),
            period_ns: queue.get_timestamp_period() as f64,
        }
    }

    pub fn enabled(&self) -> bool {
        self.query_set.is_some()
    }

    /// Pairs still free before the next resolve.
    pub fn free(&self) -> u32 {
        if self.enabled() { self.capacity - self.used.len() as u32 } else { u32::MAX }
    }

    /// Timestamp writes for a pass labelled `label` (None when disabled or full).
    pub fn writes(&mut self, label: &str) -> Option<wgpu::ComputePassTimestampWrites<'_>> {
        let qs = self.query_set.as_ref()?;
        if self.used.len() as u32 >= self.capacity {
            return None;
        }
        let k = match self.labels.iter().position(|l| l == label) {
            Some(k) => k,
            None => {
                self.labels.push(label.to_string());
                self.totals.push(0.0);
                self.labels.len() - 1
            }
        };
        let pair = self.used.len() as u32;
        self.used.push(k);
        Some(wgpu::ComputePassTimestampWrites {
            query_set: qs,
            beginning_of_pass_write_index: Some(2 * pair),
            end_of_pass_write_index: Some(2 * pair + 1),
        })
    }

    /// Resolve the used pairs and copy their ticks to `dst` at `offset`; returns the byte count.
    pub fn resolve(&self, enc: &mut wgpu::CommandEncoder, dst: &wgpu::Buffer, offset: u64) -> u64 {
        let (Some(qs), Some(rb)) = (&self.query_set, &self.resolve_buf) else { return 0 };
        let n = self.used.len() as u32;
        if n == 0 {
            return 0;
        }
        enc.resolve_query_set(qs, 0..2 * n, rb, 0);
        let bytes = n as u64 * 16;
        enc.copy_buffer_to_buffer(rb, 0, dst, offset, bytes);
        bytes
    }

    /// Zero the totals (the labels stay): a one-off pass (a priming pass) kept out of the
    /// totals that are scaled to all steps.
    pub fn reset(&mut self) {
        self.totals.iter_mut().for_each(|t| *t = 0.0);
    }

    /// Add the resolved ticks (`bytes` from `resolve`'s copy) to the totals; frees all pairs.
    pub fn accumulate(&mut self, bytes: &[u8]) {
        let ticks: Vec<u64> = bytemuck::pod_collect_to_vec(bytes);
        for (pair, &k) in self.used.iter().enumerate() {
            if 2 * pair + 1 < ticks.len() {
                let dt = ticks[2 * pair + 1].saturating_sub(ticks[2 * pair]);
                self.totals[k] += dt as f64 * self.period_ns * 1e-9;
            }
        }
        self.used.clear();
    }

    /// Seconds per label, in first-use order.
    pub fn totals(&self) -> Vec<(String, f64)> {
        self.labels.iter().cloned().zip(self.totals.iter().copied()).collect()
    }
}

/// Kernels built in a loop (one per axis, per stage, ...) as a fixed-size array; a count that
/// is off is a GPU setup error naming `what`, not a panic.
pub fn entry_array<const N: usize>(v: Vec<Entry>, what: &str) -> Result<[Entry; N]> {
    let n = v.len();
    v.try_into().map_err(|_| Error::Gpu(format!("{what}: built {n} pipelines, expected {N}")))
}

/// An entry point built once inside a loop.
pub fn entry_once(e: Option<Entry>, what: &str) -> Result<Entry> {
    e.ok_or_else(|| Error::Gpu(format!("{what}: pipeline not built")))
}
