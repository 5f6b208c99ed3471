//! Fig. 5 through a wgpu render pipeline, headless (any adapter, lavapipe included): the
//! primitives of [`RenderScene`] drawn by `shaders/output/render.wgsl` into an offscreen
//! `Rgba8Unorm` target with a `Depth32Float` buffer, read back as RGB. Same camera, same sprites
//! and triangles, same shading arithmetic as [`super::render::rasterise`]; the pictures differ
//! only where rasterisation does (pixel centres exactly on an edge, the last bit of a square root
//! or of the unorm rounding) — `tests/figures.rs` states the fraction.

use wgpu::util::DeviceExt;

use super::canvas::Canvas;
use super::render::{RenderScene, Sprite, WaterVertex, AMBIENT, BACKGROUND, LIGHT};
use crate::error::{Error, Result};
use crate::gpu::util;

/// The shader's `ViewUniform`.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, bytemuck::Pod, bytemuck::Zeroable)]
pub struct ViewUniform {
    /// Target width and height, px.
    pub size: [f32; 2],
    /// Depth units per pixel along the view direction.
    pub depth_per_px: f32,
    /// Ambient share of the shading.
    pub ambient: f32,
    /// Light direction, view space, unit (w unused).
    pub light: [f32; 4],
}
const _: () = assert!(std::mem::size_of::<ViewUniform>() == 32);

const COLOUR: wgpu::TextureFormat = wgpu::TextureFormat::Rgba8Unorm;
const DEPTH: wgpu::TextureFormat = wgpu::TextureFormat::Depth32Float;
const MODULE: &str = "output/render.wgsl";

/// Two 4-float attributes (locations 0, 1) of a 32-byte element.
const ATTRIBUTES: [wgpu::VertexAttribute; 2] = wgpu::vertex_attr_array![0 => Float32x4, 1 => Float32x4];

/// Render `scene` on `device`: its `width × height` view as RGB, top row first.
pub fn render(device: &wgpu::Device, queue: &wgpu::Queue, scene: &RenderScene) -> Result<Canvas> {
    let (w, h) = (scene.width as u32, scene.height as u32);
    let src = crate::gpu::shaders::assemble_spec(crate::shaders::module(MODULE)?)?;
    let scope = device.push_error_scope(wgpu::ErrorFilter::Validation);
    let module = util::compile_source(device, &format!("shaders/{MODULE}"), &src)?;
    let uniform = ViewUniform {
        size: [w as f32, h as f32],
        depth_per_px: scene.depth_per_px,
        ambient: AMBIENT,
        light: [LIGHT[0], LIGHT[1], LIGHT[2], 0.0],
    };
    let ubuf = util::buffer_init(device, "render view", bytemuck::bytes_of(&uniform), wgpu::BufferUsages::UNIFORM);
    let layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
        label: Some("render view"),
        entries: &[wgpu::BindGroupLayoutEntry {
            binding: 0,
            visibility: wgpu::ShaderStages::VERTEX_FRAGMENT,
            ty: wgpu::BindingType::Buffer {
                ty: wgpu::BufferBindingType::Uniform,
                has_dynamic_offset: false,
                min_binding_size: None,
            },
            count: None,
        }],
    });
    let bind = device.create_bind_group(&wgpu::BindGroupDescriptor {
        label: Some("render view"),
        layout: &layout,
        entries: &[wgpu::BindGroupEntry { binding: 0, resource: ubuf.as_entire_binding() }],
    });
    let pl = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
        label: Some("render"),
        bind_group_layouts: &[Some(&layout)],
        immediate_size: 0,
    });
    let pipeline = |label: &str, vs: &str, fs: &str, step: wgpu::VertexStepMode, topology, write_depth: bool, blend| {
        device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
            label: Some(label),
            layout: Some(&pl),
            vertex: wgpu::VertexState {
                module: &module.module,
                entry_point: Some(vs),
                compilation_options: Default::default(),
                buffers: &[Some(wgpu::VertexBufferLayout {
                    array_stride: 32,
                    step_mode: step,
                    attributes: &ATTRIBUTES,
                })],
            },
            primitive: wgpu::PrimitiveState { topology, cull_mode: None, ..Default::default() },
            depth_stencil: Some(wgpu::DepthStencilState {
                format: DEPTH,
                depth_write_enabled: Some(write_depth),
                depth_compare: Some(wgpu::CompareFunction::Less),
                stencil: Default::default(),
                bias: Default::default(),
            }),
            multisample: Default::default(),
            fragment: Some(wgpu::FragmentState {
                module: &module.module,
                entry_point: Some(fs),
                compilation_options: Default::default(),
                targets: &[Some(wgpu::ColorTargetState { format: COLOUR, blend, write_mask: wgpu::ColorWrites::ALL })],
            }),
            multiview_mask: None,
            cache: None,
        })
    };
    let spheres = pipeline(
        "render spheres",
        "sphere_vertex",
        "sphere_fragment",
        wgpu::VertexStepMode::Instance,
        wgpu::PrimitiveTopology::TriangleStrip,
        true,
        None,
    );
    let water = pipeline(
        "render water",
        "water_vertex",
        "water_fragment",
        wgpu::VertexStepMode::Vertex,
        wgpu::PrimitiveTopology::TriangleList,
        false,
        Some(wgpu::BlendState::ALPHA_BLENDING),
    );
    let target = |format, usage, label| {
        device.create_texture(&wgpu::TextureDescriptor {
            label: Some(label),
            size: wgpu::Extent3d { width: w, height: h, depth_or_array_layers: 1 },
            mip_level_count: 1,
            sample_count: 1,
            dimension: wgpu::TextureDimension::D2,
            format,
            usage,
            view_formats: &[],
        })
    };
    let colour =
        target(COLOUR, wgpu::TextureUsages::RENDER_ATTACHMENT | wgpu::TextureUsages::COPY_SRC, "render colour");
    let depth = target(DEPTH, wgpu::TextureUsages::RENDER_ATTACHMENT, "render depth");
    let cview = colour.create_view(&Default::default());
    let dview = depth.create_view(&Default::default());
    let vb = |label, bytes: &[u8]| {
        // An empty list still needs a buffer to bind: one zero element.
        let data: Vec<u8> = if bytes.is_empty() { vec![0; 32] } else { bytes.to_vec() };
        device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some(label),
            contents: &data,
            usage: wgpu::BufferUsages::VERTEX,
        })
    };
    let sprite_buf = vb("render sprites", bytemuck::cast_slice::<Sprite, u8>(&scene.sprites));
    let water_buf = vb("render water", bytemuck::cast_slice::<WaterVertex, u8>(&scene.water));
    let row = (4 * w).div_ceil(wgpu::COPY_BYTES_PER_ROW_ALIGNMENT) * wgpu::COPY_BYTES_PER_ROW_ALIGNMENT;
    let readback = util::buffer(
        device,
        "render readback",
        (row * h) as u64,
        wgpu::BufferUsages::COPY_DST | wgpu::BufferUsages::MAP_READ,
    );
    let bg = BACKGROUND.map(|c| c as f64 / 255.0);
    let mut enc = device.create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some("render") });
    {
        let mut pass = enc.begin_render_pass(&wgpu::RenderPassDescriptor {
            label: Some("render figure"),
            color_attachments: &[Some(wgpu::RenderPassColorAttachment {
                view: &cview,
                depth_slice: None,
                resolve_target: None,
                ops: wgpu::Operations {
                    load: wgpu::LoadOp::Clear(wgpu::Color { r: bg[0], g: bg[1], b: bg[2], a: 1.0 }),
                    store: wgpu::StoreOp::Store,
                },
            })],
            depth_stencil_attachment: Some(wgpu::RenderPassDepthStencilAttachment {
                view: &dview,
                depth_ops: Some(wgpu::Operations { load: wgpu::LoadOp::Clear(1.0), store: wgpu::StoreOp::Store }),
                stencil_ops: None,
            }),
            timestamp_writes: None,
            occlusion_query_set: None,
            multiview_mask: None,
        });
        pass.set_bind_group(0, &bind, &[]);
        if !scene.sprites.is_empty() {
            pass.set_pipeline(&spheres);
            pass.set_vertex_buffer(0, sprite_buf.slice(..));
            pass.draw(0..4, 0..scene.sprites.len() as u32);
        }
        if !scene.water.is_empty() {
            pass.set_pipeline(&water);
            pass.set_vertex_buffer(0, water_buf.slice(..));
            pass.draw(0..scene.water.len() as u32, 0..1);
        }
    }
    enc.copy_texture_to_buffer(
        wgpu::TexelCopyTextureInfo {
            texture: &colour,
            mip_level: 0,
            origin: wgpu::Origin3d::ZERO,
            aspect: wgpu::TextureAspect::All,
        },
        wgpu::TexelCopyBufferInfo {
            buffer: &readback,
            layout: wgpu::TexelCopyBufferLayout { offset: 0, bytes_per_row: Some(row), rows_per_image: Some(h) },
        },
        wgpu::Extent3d { width: w, height: h, depth_or_array_layers: 1 },
    );
    queue.submit([enc.finish()]);
    util::pop_scope(scope, "render pipeline (shaders/output/render.wgsl)")?;
    let bytes = util::map_read(device, &readback, (row * h) as u64)?;
    let mut c = Canvas::new(scene.width, scene.height, BACKGROUND);
    for y in 0..scene.height {
        for x in 0..scene.width {
            let k = y * row as usize + 4 * x;
            c.put(x as i64, y as i64, [bytes[k], bytes[k + 1], bytes[k + 2]]);
        }
    }
    if c.width == 0 {
        return Err(Error::Gpu("render: empty target".into()));
    }
    Ok(c)
}
