//! Split arrays (`cdema::gpu::window`): on a device whose storage bindings are capped at
//! 32 KiB, the pour's contact histories (216 spheres × 24 slots × 48 B = 249 KB), pair outputs
//! and wall histories (69 KB) are bound as 8, 8 and 3 windows of one buffer each; the run must
//! give the same bits as on the adapter's own limits, where each is one binding. The windows
//! change which binding a kernel reads, never an operation, so the comparison is exact.
//! Skipped out loud without an adapter (`tests/common/gpu.rs`).

mod common;

use cdema::backend::Backend;
use cdema::dem::gpu::GpuBackend;

/// The adapter's limits with storage bindings capped at `binding` bytes.
fn capped_device(ctx: &cdema::gpu::GpuContext, binding: u64) -> (wgpu::Device, wgpu::Queue) {
    let mut limits = ctx.adapter.limits();
    limits.max_storage_buffer_binding_size = binding;
    pollster::block_on(ctx.adapter.request_device(&wgpu::DeviceDescriptor {
        label: Some("capped bindings"),
        required_features: ctx.device.features(),
        required_limits: limits,
        experimental_features: Default::default(),
        memory_hints: wgpu::MemoryHints::Performance,
        trace: Default::default(),
    }))
    .expect("a device with smaller storage bindings")
}

#[test]
fn windowed_histories_give_the_same_bits() {
    let sc = common::scenes::pour(6, 7, common::scenes::glass_law());
    let Some(ctx) = common::gpu::context() else { return };
    let (device, queue) = capped_device(&ctx, 32 << 10);
    let mut whole = GpuBackend::new(&ctx, &sc).expect("GPU backend");
    let mut split = GpuBackend::with_device(&device, &queue, &sc).expect("GPU backend on capped bindings");
    for name in ["hist", "hist_new", "pair_out", "wall_hist"] {
        assert_eq!(whole.buffers.windows(name), 1, "`{name}` fits one binding on the adapter's limits");
    }
    // 32 KiB / 768 B = 42 quanta: windows of 32256 B (672 histories, 504 wall histories).
    assert_eq!(split.buffers.windows("hist"), 8);
    assert_eq!(split.buffers.windows("pair_out"), 8);
    assert_eq!(split.buffers.windows("wall_hist"), 3);
    // Long enough for the lowest layer to land on the floor and for rebuilds to move
    // histories between slots (and so between windows).
    let steps = 800;
    whole.advance(steps).unwrap();
    split.advance(steps).unwrap();
    let (a, b) = (whole.snapshot().unwrap(), split.snapshot().unwrap());
    assert!(a.rebuilds > 2, "rebuilds {}: the run should rebuild its lists", a.rebuilds);
    assert!(a.max_contacts > 0, "the pour should touch by step {steps}");
    assert!(a.wall_hist.iter().any(|h| h.xi_d[3] > 0.0), "a wall contact by step {steps}");
    assert_eq!(a.rebuilds, b.rebuilds);
    assert_eq!(bytemuck::cast_slice::<_, u8>(&a.spheres), bytemuck::cast_slice::<_, u8>(&b.spheres));
    assert_eq!(bytemuck::cast_slice::<_, u8>(&a.energy), bytemuck::cast_slice::<_, u8>(&b.energy));
    assert_eq!(bytemuck::cast_slice::<_, u8>(&a.wall_hist), bytemuck::cast_slice::<_, u8>(&b.wall_hist));
    assert_eq!(bytemuck::cast_slice::<_, u8>(&a.wear), bytemuck::cast_slice::<_, u8>(&b.wear));
    let (ca, cb) = (whole.contact_state().unwrap(), split.contact_state().unwrap());
    assert!(ca.hist.iter().any(|h| h.xi_d[3] > 0.0), "a pair contact by step {steps}");
    assert_eq!(ca.counts, cb.counts);
    assert_eq!(ca.partners, cb.partners);
    assert_eq!(bytemuck::cast_slice::<_, u8>(&ca.hist), bytemuck::cast_slice::<_, u8>(&cb.hist));
}

/// The limit check: on 32 KiB bindings a split array may hold (32 - 6) / 2 = 13 windows; one
/// of 14 windows' worth is reported with its size and the limit, an unsplit array (`nbr`) over
/// one binding too.
#[test]
fn split_arrays_are_checked_against_their_windows() {
    let mut limits = wgpu::Limits { max_storage_buffer_binding_size: 32 << 10, ..Default::default() };
    limits.max_storage_buffers_per_shader_stage = 32;
    let window = cdema::gpu::window::window_bytes(&limits);
    assert_eq!(window, 32256);
    assert_eq!(cdema::dem::gpu::split_limit(&limits), 13 * window);
    // 216 spheres × 24 slots × 48 B = 248,832 B of histories: within 13 windows.
    let sc = common::scenes::pour(6, 7, common::scenes::glass_law());
    cdema::dem::gpu::check_limits(&sc, &limits).expect("the pour fits 32 KiB windows");
    // 512 spheres: `hist` 589,824 B > 13 windows (419,328 B); `nbr` 51,200 B > 32 KiB.
    let big = common::scenes::pour(8, 7, common::scenes::glass_law());
    let e = cdema::dem::gpu::check_limits(&big, &limits).unwrap_err().to_string();
    assert!(e.contains("`nbr`"), "{e}");
    assert!(e.contains("`hist`"), "{e}");
}
