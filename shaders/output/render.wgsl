//! Fig. 5 on the GPU (`src/output/render_gpu.rs`): the CPU rasteriser's primitives
//! (`src/output/render.rs`) through a render pipeline. Two pipelines over one uniform:
//! * `sphere_vertex` / `sphere_fragment`: one instance per sphere sprite (instance vertex
//!   buffer of `Sprite`), a 4-vertex strip covering the circle + 1 px; a fragment whose pixel
//!   centre lies inside the circle (ρ² < R²) writes the impostor's depth d_c − √(R² − ρ²) k and
//!   its Lambert-shaded colour; depth test "less", depth written.
//! * `water_vertex` / `water_fragment`: the surface triangles (vertex buffer of `WaterVertex`),
//!   flat colour and opacity, depth test "less" against the spheres, no depth write, blended
//!   src-alpha over.
//! Reads: the uniform `view` and the vertex buffers. Writes: the colour and depth targets.
//! Invariant: the arithmetic is the CPU's (`sphere_pixel` in render.rs), in f32.

/// The view: target size (px), depth units per pixel, ambient share, light (view space, unit).
struct ViewUniform {
    size: vec2<f32>,
    depth_per_px: f32,
    ambient: f32,
    light: vec4<f32>,
}

@group(0) @binding(0) var<uniform> view: ViewUniform;

/// Pixels (y down) to clip space.
fn to_clip(px: vec2<f32>, depth: f32) -> vec4<f32> {
    return vec4<f32>(px.x / view.size.x * 2.0 - 1.0, 1.0 - px.y / view.size.y * 2.0, depth, 1.0);
}

/// One sphere on the screen (instance vertex buffer; Rust `render::Sprite`).
struct Sprite {
    /// Centre x, y (px, y down), depth of the centre in [0, 1], radius (px).
    @location(0) centre_depth_radius: vec4<f32>,
    /// Colour 0–1 (alpha unused).
    @location(1) colour: vec4<f32>,
}

/// One vertex of a water triangle (vertex buffer; Rust `render::WaterVertex`).
struct WaterVertex {
    /// x, y (px, y down), depth in [0, 1], unused.
    @location(0) position: vec4<f32>,
    /// Colour 0–1 and opacity.
    @location(1) colour: vec4<f32>,
}

struct SpriteOut {
    @builtin(position) position: vec4<f32>,
    /// Centre x, y (px), centre depth, radius (px).
    @location(0) @interpolate(flat) sprite: vec4<f32>,
    @location(1) @interpolate(flat) colour: vec4<f32>,
}

@vertex
fn sphere_vertex(@builtin(vertex_index) v: u32, sprite: Sprite) -> SpriteOut {
    let corner = vec2<f32>(f32(v & 1u), f32(v >> 1u)) * 2.0 - 1.0;
    let c = sprite.centre_depth_radius;
    let px = c.xy + corner * (c.w + 1.0);
    var out: SpriteOut;
    out.position = to_clip(px, 0.0);
    out.sprite = c;
    out.colour = sprite.colour;
    return out;
}

struct SphereFragment {
    @location(0) colour: vec4<f32>,
    @builtin(frag_depth) depth: f32,
}

@fragment
fn sphere_fragment(in: SpriteOut) -> SphereFragment {
    let d = in.position.xy - in.sprite.xy;
    let r = in.sprite.w;
    let rho2 = d.x * d.x + d.y * d.y;
    if rho2 >= r * r {
        discard;
    }
    let dz = sqrt(r * r - rho2);
    let n = vec3<f32>(d.x / r, -d.y / r, dz / r);
    let ndl = n.x * view.light.x + n.y * view.light.y + n.z * view.light.z;
    let shade = view.ambient + (1.0 - view.ambient) * max(ndl, 0.0);
    let depth = in.sprite.z - dz * view.depth_per_px;
    if depth < 0.0 {
        discard;
    }
    var out: SphereFragment;
    out.colour = vec4<f32>(in.colour.rgb * shade, 1.0);
    out.depth = depth;
    return out;
}

struct WaterOut {
    @builtin(position) position: vec4<f32>,
    @location(0) @interpolate(flat) colour: vec4<f32>,
}

@vertex
fn water_vertex(vertex: WaterVertex) -> WaterOut {
    var out: WaterOut;
    out.position = to_clip(vertex.position.xy, vertex.position.z);
    out.colour = vertex.colour;
    return out;
}

@fragment
fn water_fragment(in: WaterOut) -> @location(0) vec4<f32> {
    return in.colour;
}
