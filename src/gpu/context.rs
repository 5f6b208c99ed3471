//! Adapter and device creation. Without `WGPU_BACKEND` the adapter comes from Vulkan, Metal or
//! DX12 ([`wgpu::Backends::PRIMARY`]); GL (EGL/WGL) is probed only when none of them has an
//! adapter. `WGPU_BACKEND` (a comma list: `vulkan`, `gl`, ...) names the backends instead.
//! `WGPU_ADAPTER_NAME` (a case-insensitive substring) picks an adapter without panicking, and
//! the device is requested with the adapter's own limits (not WebGPU's defaults) so large cases
//! fit. Only TIMESTAMP_QUERY is requested, and only where present: the kernels need no f64, no
//! float atomics and no subgroups.
//!
//! Headless machines: Mesa's implicit Vulkan layer `VK_LAYER_MESA_device_select` connects to a
//! Wayland display to rank devices, and libwayland prints `error: XDG_RUNTIME_DIR is invalid or
//! not set in the environment.` on stderr when there is none. [`quiet_headless_probe`] (called
//! by the CLI at start-up) turns that layer off where no Wayland display can be reached.

use std::sync::{Arc, Mutex};

use crate::error::{Error, Result};

/// The first fatal device event of a watched context ([`GpuContext::watch_errors`]), in words.
pub type LostFlag = Arc<Mutex<Option<String>>>;

/// An adapter with its device and queue.
#[derive(Clone)]
pub struct GpuContext {
    pub instance: wgpu::Instance,
    pub adapter: wgpu::Adapter,
    pub device: wgpu::Device,
    pub queue: wgpu::Queue,
    /// Timestamp queries are enabled on the device.
    pub timestamps: bool,
}

fn device_type(t: wgpu::DeviceType) -> &'static str {
    match t {
        wgpu::DeviceType::Other => "other",
        wgpu::DeviceType::IntegratedGpu => "integrated GPU",
        wgpu::DeviceType::DiscreteGpu => "discrete GPU",
        wgpu::DeviceType::VirtualGpu => "virtual GPU",
        wgpu::DeviceType::Cpu => "CPU (software)",
    }
}

fn describe(info: &wgpu::AdapterInfo) -> String {
    format!("{} ({:?}, {})", info.name, info.backend, device_type(info.device_type))
}

/// An instance on `backends` (flags and backend options from the environment).
fn instance_on(backends: wgpu::Backends) -> wgpu::Instance {
    let mut d = wgpu::InstanceDescriptor::new_without_display_handle_from_env();
    d.backends = backends;
    wgpu::Instance::new(d)
}

/// The backend sets to try in order: `WGPU_BACKEND`'s alone when it is set, else Vulkan / Metal /
/// DX12 and then GL.
fn backend_tiers() -> Vec<wgpu::Backends> {
    match wgpu::Backends::from_env() {
        Some(b) => vec![b],
        None => vec![wgpu::Backends::PRIMARY, wgpu::Backends::SECONDARY],
    }
}

/// The first tier with an adapter: its instance and adapters (the last tier's, empty, if none).
fn enumerate() -> (wgpu::Instance, Vec<wgpu::Adapter>, bool) {
    let tiers = backend_tiers();
    let last = tiers.len() - 1;
    for (k, b) in tiers.into_iter().enumerate() {
        let instance = instance_on(b);
        let adapters = pollster::block_on(instance.enumerate_adapters(wgpu::Backends::all()));
        if !adapters.is_empty() || k == last {
            return (instance, adapters, k < last);
        }
    }
    unreachable!("backend_tiers is never empty")
}

fn pick_adapter() -> Result<(wgpu::Instance, wgpu::Adapter)> {
    if let Ok(want) = std::env::var("WGPU_ADAPTER_NAME") {
        let want_l = want.to_lowercase();
        let mut names = Vec::new();
        for b in backend_tiers() {
            let instance = instance_on(b);
            let adapters = pollster::block_on(instance.enumerate_adapters(wgpu::Backends::all()));
            names.extend(adapters.iter().map(|a| describe(&a.get_info())));
            if let Some(a) = adapters.into_iter().find(|a| a.get_info().name.to_lowercase().contains(&want_l)) {
                return Ok((instance, a));
            }
        }
        return Err(Error::Gpu(format!(
            "WGPU_ADAPTER_NAME={want:?} matches no adapter; found: {}",
            if names.is_empty() { "none".to_string() } else { names.join("; ") }
        )));
    }
    let opts = wgpu::RequestAdapterOptions {
        power_preference: wgpu::PowerPreference::from_env().unwrap_or(wgpu::PowerPreference::HighPerformance),
        ..Default::default()
    };
    let mut last_err = String::from("no backend tried");
    for b in backend_tiers() {
        let instance = instance_on(b);
        match pollster::block_on(instance.request_adapter(&opts)) {
            Ok(a) => return Ok((instance, a)),
            Err(e) => last_err = e.to_string(),
        }
    }
    Err(Error::Gpu(format!("no GPU adapter: {last_err}")))
}

/// Turn Mesa's `VK_LAYER_MESA_device_select` off (`NODEVICE_SELECT=1`) when no Wayland display
/// can be reached: neither `XDG_RUNTIME_DIR` nor `WAYLAND_SOCKET` is set and `WAYLAND_DISPLAY`
/// is not an absolute path. The layer's Wayland probe would then fail anyway, after libwayland
/// printed `error: XDG_RUNTIME_DIR is invalid or not set in the environment.` (twice: once per
/// Vulkan instance); without the layer the loader lists the devices in its own order and
/// [`GpuContext::new`] still picks by power preference. Left alone when the user set
/// `NODEVICE_SELECT`, `MESA_VK_DEVICE_SELECT` or `DRI_PRIME` (choices the layer implements).
///
/// It sets a process environment variable: call it at start-up, before other threads exist
/// (the CLI calls it first thing in `main`).
pub fn quiet_headless_probe() {
    let set = |k: &str| std::env::var_os(k).is_some_and(|v| !v.is_empty());
    let wayland_reachable = set("XDG_RUNTIME_DIR")
        || set("WAYLAND_SOCKET")
        || std::env::var_os("WAYLAND_DISPLAY").is_some_and(|d| std::path::Path::new(&d).is_absolute());
    let user_choice = set("NODEVICE_SELECT") || set("MESA_VK_DEVICE_SELECT") || set("DRI_PRIME");
    if cfg!(target_os = "linux") && !wayland_reachable && !user_choice {
        std::env::set_var("NODEVICE_SELECT", "1");
    }
}

impl GpuContext {
    /// Adapter from the environment, device with the adapter's limits.
    pub fn new() -> Result<GpuContext> {
        let (instance, adapter) = pick_adapter()?;
        let timestamps = adapter.features().contains(wgpu::Features::TIMESTAMP_QUERY)
            && std::env::var("CDEMA_GPU_TIMESTAMPS").map(|v| v != "0").unwrap_or(true);
        let features =
            if timestamps { wgpu::Features::TIMESTAMP_QUERY } else { wgpu::Features::empty() };
        let (device, queue) = pollster::block_on(adapter.request_device(&wgpu::DeviceDescriptor {
            label: Some("cdema"),
            required_features: features,
            required_limits: adapter.limits(),
            experimental_features: Default::default(),
            memory_hints: wgpu::MemoryHints::Performance,
            trace: Default::default(),
        }))
        .map_err(|e| Error::Gpu(format!("{}: device request failed: {e}", describe(&adapter.get_info()))))?;
        Ok(GpuContext { instance, adapter, device, queue, timestamps })
    }

    /// "name (backend, device type)".
    pub fn adapter_info(&self) -> String {
        describe(&self.adapter.get_info())
    }

    /// Watch the device for the failures a long run must stop on: a device loss
    /// (`set_device_lost_callback`) and errors no error scope caught (out of memory, internal;
    /// `on_uncaptured_error`, whose default would panic). The returned flag gets the first
    /// cause, in words; the driver ([`crate::sim::RunOptions::device_lost`]) checks it after
    /// each advance and stops the run naming it. Call once per context (`cdema run` does).
    pub fn watch_errors(&self) -> LostFlag {
        let flag: LostFlag = Arc::new(Mutex::new(None));
        let f = flag.clone();
        self.device.set_device_lost_callback(move |reason, msg| {
            if let Ok(mut g) = f.lock() {
                g.get_or_insert_with(|| format!("device lost ({reason:?}): {msg}"));
            }
        });
        let f = flag.clone();
        self.device.on_uncaptured_error(Arc::new(move |e: wgpu::Error| {
            let what = match &e {
                wgpu::Error::OutOfMemory { .. } => format!("out of GPU memory: {e}"),
                _ => format!("GPU error: {e}"),
            };
            if let Ok(mut g) = f.lock() {
                g.get_or_insert(what);
            }
        }));
        flag
    }

    /// true for software rasterisers such as lavapipe / llvmpipe.
    pub fn is_software(&self) -> bool {
        self.adapter.get_info().device_type == wgpu::DeviceType::Cpu
    }
}

/// Every adapter of the first backend tier that has one (see the module docs), with backend,
/// type, key limits and features (for `cdema info`).
pub fn adapters_report() -> String {
    let (_instance, adapters, gl_skipped) = enumerate();
    if adapters.is_empty() {
        return "no GPU adapters found (the CPU path still works)\n".to_string();
    }
    let mut s = String::new();
    for (k, a) in adapters.iter().enumerate() {
        let info = a.get_info();
        let l = a.limits();
        let f = a.features();
        s.push_str(&format!("adapter {k}: {}\n", describe(&info)));
        if !info.driver.is_empty() || !info.driver_info.is_empty() {
            s.push_str(&format!("  driver: {} {}\n", info.driver, info.driver_info));
        }
        s.push_str(&format!(
            "  limits: storage binding {} MiB, buffer {} MiB, {} storage buffers/stage, \
             {} workgroups/dim, {} invocations/workgroup\n",
            l.max_storage_buffer_binding_size >> 20,
            l.max_buffer_size >> 20,
            l.max_storage_buffers_per_shader_stage,
            l.max_compute_workgroups_per_dimension,
            l.max_compute_invocations_per_workgroup,
        ));
        let yes = |x: wgpu::Features| if f.contains(x) { "yes" } else { "no" };
        s.push_str(&format!(
            "  features: timestamp query {}, f64 {}, f32 atomics {}, subgroups {}\n",
            yes(wgpu::Features::TIMESTAMP_QUERY),
            yes(wgpu::Features::SHADER_F64),
            yes(wgpu::Features::SHADER_FLOAT32_ATOMIC),
            yes(wgpu::Features::SUBGROUP),
        ));
    }
    if gl_skipped {
        s.push_str("GL adapters: not probed (a Vulkan/Metal/DX12 adapter exists; WGPU_BACKEND=gl lists them)\n");
    }
    s
}
