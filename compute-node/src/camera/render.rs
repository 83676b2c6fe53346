//! The rendered camera's image: a pinhole view of the arena from the fixed camera, drawn from
//! the true poses. The ground (z = 0) is a two-tone tiled floor with a fine random texture;
//! each vehicle carries a tag36h11 tag on a dark plate, drawn through the homography of its
//! pose with area sampling on its edges; then exposure, a Gaussian blur and read noise.
//!
//! Pixel convention: pixel `(i, j)` has its centre at image coordinates `(i, j)`, the
//! intrinsics' projection `u = f_x X/Z + c_x` (so `c_x = (W − 1)/2` is the image centre).
//! The floor seen from a fixed camera does not move: it is drawn once, at construction.

use nalgebra::{Isometry3, Matrix3, Vector3};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

use super::config::CameraConfig;
use super::error::CameraError;
use super::imaging::{Intrinsics, SensorConfig, TAG36H11_CODES};
use super::tag_pattern::TagPattern;

/// An 8-bit grey image, rows top to bottom, no padding.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct GrayImage {
    pub width: u32,
    pub height: u32,
    pub pixels: Vec<u8>,
}

impl GrayImage {
    /// Box-filtered copy `factor` times smaller (the edge rows/columns that do not fill a box
    /// are dropped).
    pub fn downscaled(&self, factor: u32) -> GrayImage {
        let f = factor.max(1) as usize;
        let (w, h) = (self.width as usize / f, self.height as usize / f);
        let mut pixels = Vec::with_capacity(w * h);
        let stride = self.width as usize;
        for y in 0..h {
            for x in 0..w {
                let mut sum = 0u32;
                for dy in 0..f {
                    let row = (y * f + dy) * stride + x * f;
                    sum += self.pixels[row..row + f]
                        .iter()
                        .map(|p| u32::from(*p))
                        .sum::<u32>();
                }
                pixels.push((sum as f64 / (f * f) as f64).round() as u8);
            }
        }
        GrayImage {
            width: w as u32,
            height: h as u32,
            pixels,
        }
    }
}

/// A pixel rectangle `[x0, x1) × [y0, y1)`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Rect {
    pub x0: usize,
    pub y0: usize,
    pub x1: usize,
    pub y1: usize,
}

impl Rect {
    pub fn is_empty(&self) -> bool {
        self.x0 >= self.x1 || self.y0 >= self.y1
    }

    pub fn area(&self) -> usize {
        if self.is_empty() {
            0
        } else {
            (self.x1 - self.x0) * (self.y1 - self.y0)
        }
    }

    /// The smallest rectangle holding both.
    pub fn union(&self, o: &Rect) -> Rect {
        Rect {
            x0: self.x0.min(o.x0),
            y0: self.y0.min(o.y0),
            x1: self.x1.max(o.x1),
            y1: self.y1.max(o.y1),
        }
    }

    pub fn overlaps(&self, o: &Rect) -> bool {
        self.x0 < o.x1 && o.x0 < self.x1 && self.y0 < o.y1 && o.y0 < self.y1
    }

    /// Grown by `m` px on every side, clipped to a `w × h` image.
    pub fn grown(&self, m: usize, w: usize, h: usize) -> Rect {
        Rect {
            x0: self.x0.saturating_sub(m),
            y0: self.y0.saturating_sub(m),
            x1: (self.x1 + m).min(w),
            y1: (self.y1 + m).min(h),
        }
    }
}

/// The box `[u0, v0, u1, v1]` of image points (a tag's corners).
pub fn bounds(points: &[[f64; 2]]) -> [f64; 4] {
    points.iter().fold(
        [
            f64::INFINITY,
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::NEG_INFINITY,
        ],
        |[u0, v0, u1, v1], [u, v]| [u0.min(*u), v0.min(*v), u1.max(*u), v1.max(*v)],
    )
}

/// One tag in the scene. Tag frame: origin at the tag's centre, z out of the printed face,
/// x along the pattern's columns, y along its rows upwards (row 0 of the pattern is at +y).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TagInstance {
    pub tag_id: u32,
    pub world_from_tag: Isometry3<f64>,
}

/// Radiance of the plate under a tag (a dark chassis or frame), grey level.
const PLATE_GREY: f32 = 45.0;
/// Side of the plate under a tag, in tag sizes (black square edges).
pub const PLATE_SCALE: f64 = 1.6;
/// What the camera sees above the horizon (a far wall), grey level.
const SKY_GREY: f32 = 170.0;

/// The renderer of one fixed camera; buffers allocated once.
pub struct Renderer {
    intr: Intrinsics,
    camera_from_world: Isometry3<f64>,
    sensor: SensorConfig,
    tag_size_m: f64,
    patterns: Vec<Option<TagPattern>>,
    floor: Vec<f32>,
    radiance: Vec<f32>,
    /// Where tags were drawn into `radiance` (restored to the floor before the next frame).
    dirty: Vec<Rect>,
    scratch: Vec<f32>,
    /// One row of the vertical pass.
    row: Vec<f32>,
    kernel: Vec<f32>,
    rng: ChaCha8Rng,
    image: GrayImage,
}

impl Renderer {
    pub fn new(
        intr: &Intrinsics,
        world_from_camera: &Isometry3<f64>,
        sensor: &SensorConfig,
        tag_size_m: f64,
        seed: u64,
    ) -> Result<Self, CameraError> {
        intr.validate()?;
        sensor.validate()?;
        atoc_control::check::positive("tags.size_m", tag_size_m)?;
        let n = intr.width_px as usize * intr.height_px as usize;
        let mut r = Self {
            intr: intr.clone(),
            camera_from_world: world_from_camera.inverse(),
            sensor: sensor.clone(),
            tag_size_m,
            patterns: (0..TAG36H11_CODES).map(|_| None).collect(),
            floor: vec![0.0; n],
            radiance: vec![0.0; n],
            dirty: Vec::new(),
            scratch: vec![0.0; n],
            row: vec![0.0; intr.width_px as usize],
            kernel: gaussian_kernel(sensor.blur_sigma_px),
            rng: ChaCha8Rng::seed_from_u64(seed),
            image: GrayImage {
                width: intr.width_px,
                height: intr.height_px,
                pixels: vec![0; n],
            },
        };
        r.draw_floor(world_from_camera);
        r.radiance.copy_from_slice(&r.floor);
        Ok(r)
    }

    /// The renderer of `cfg`'s rendered camera at its placement.
    pub fn for_camera(cfg: &CameraConfig, seed: u64) -> Result<Self, CameraError> {
        let r = &cfg.rendered;
        let w_c = cfg.world_from_camera.isometry();
        Self::new(&r.intrinsics, &w_c, &r.sensor, r.tags.size_m, seed)
    }

    pub fn intrinsics(&self) -> &Intrinsics {
        &self.intr
    }

    /// The last rendered frame.
    pub fn image(&self) -> &GrayImage {
        &self.image
    }

    /// Renders a frame of `tags` (tags behind the camera, seen from the back or with an id
    /// outside tag36h11 are not drawn) and returns it.
    pub fn render(&mut self, tags: &[TagInstance]) -> &GrayImage {
        let full = self.full_rect();
        self.render_in(tags, &[full]);
        &self.image
    }

    /// The whole image as a [`Rect`].
    pub fn full_rect(&self) -> Rect {
        Rect {
            x0: 0,
            y0: 0,
            x1: self.intr.width_px as usize,
            y1: self.intr.height_px as usize,
        }
    }

    /// Renders only the pixels of `regions` (a tracker's search windows): inside them the image
    /// is what [`Self::render`] would give (the same scene, blur and noise statistics); outside
    /// them it keeps older frames' pixels. The blur is linear and local, so a region needs the
    /// scene only within the kernel's radius around it.
    pub fn render_in(&mut self, tags: &[TagInstance], regions: &[Rect]) {
        // Far to near, so a nearer tag hides a farther one.
        let mut order: Vec<(f64, TagInstance)> = tags
            .iter()
            .map(|t| {
                let c = self.camera_from_world * t.world_from_tag;
                (c.translation.vector.z, *t)
            })
            .collect();
        order.sort_by(|a, b| b.0.total_cmp(&a.0));
        for (_, t) in order {
            if let Some(r) = self.draw_tag(&t) {
                self.dirty.push(r);
            }
        }
        for r in regions {
            self.finish(r);
        }
        let w = self.intr.width_px as usize;
        for r in std::mem::take(&mut self.dirty) {
            for y in r.y0..r.y1 {
                let row = y * w;
                self.radiance[row + r.x0..row + r.x1]
                    .copy_from_slice(&self.floor[row + r.x0..row + r.x1]);
            }
        }
    }

    fn draw_floor(&mut self, world_from_camera: &Isometry3<f64>) {
        let (w, h) = (self.intr.width_px as usize, self.intr.height_px as usize);
        let rot = world_from_camera.rotation.to_rotation_matrix().into_inner();
        let c = world_from_camera.translation.vector;
        let tile = self.sensor.ground_tile_m;
        for j in 0..h {
            for i in 0..w {
                let ray_c = Vector3::new(
                    (i as f64 - self.intr.cx_px) / self.intr.fx_px,
                    (j as f64 - self.intr.cy_px) / self.intr.fy_px,
                    1.0,
                );
                let d = rot * ray_c;
                let v = if d.z < -1e-9 && c.z > 0.0 {
                    let t = -c.z / d.z;
                    floor_grey(c.x + t * d.x, c.y + t * d.y, tile)
                } else {
                    SKY_GREY
                };
                self.floor[j * w + i] = v;
            }
        }
    }

    fn pattern(&mut self, tag_id: u32) -> Option<&TagPattern> {
        let slot = self.patterns.get_mut(tag_id as usize)?;
        if slot.is_none() {
            *slot = TagPattern::tag36h11(tag_id);
        }
        slot.as_ref()
    }

    /// Draws the plate and the tag by inverse homography, `s × s` samples per pixel.
    fn draw_tag(&mut self, t: &TagInstance) -> Option<Rect> {
        let cam_from_tag = self.camera_from_world * t.world_from_tag;
        let rot = cam_from_tag.rotation.to_rotation_matrix().into_inner();
        let p = cam_from_tag.translation.vector;
        // Seen from the back (the camera behind the face's plane): invisible.
        if p.dot(&rot.column(2)) >= 0.0 {
            return None;
        }
        let half_plate = 0.5 * PLATE_SCALE * self.tag_size_m;
        let mut corners = [[0.0; 2]; 4];
        for (k, (sx, sy)) in [(-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)]
            .into_iter()
            .enumerate()
        {
            let pc = cam_from_tag * nalgebra::Point3::new(sx * half_plate, sy * half_plate, 0.0);
            match self.intr.project(&pc.coords) {
                Some(uv) => corners[k] = uv,
                None => return None, // partly behind the camera
            }
        }
        let (w, h) = (self.intr.width_px as i64, self.intr.height_px as i64);
        let [u0, v0, u1, v1] = bounds(&corners);
        let (min_u, max_u) = (u0.floor() as i64, u1.ceil() as i64);
        let (min_v, max_v) = (v0.floor() as i64, v1.ceil() as i64);
        let (i0, i1) = (min_u.max(0), max_u.min(w - 1));
        let (j0, j1) = (min_v.max(0), max_v.min(h - 1));
        if i0 > i1 || j0 > j1 {
            return None;
        }
        // Image of the tag plane: [u v 1]ᵀ ∝ K [r1 r2 t] [x y 1]ᵀ.
        let k = Matrix3::new(
            self.intr.fx_px,
            0.0,
            self.intr.cx_px,
            0.0,
            self.intr.fy_px,
            self.intr.cy_px,
            0.0,
            0.0,
            1.0,
        );
        let mut m = Matrix3::zeros();
        m.set_column(0, &rot.column(0));
        m.set_column(1, &rot.column(1));
        m.set_column(2, &p);
        let Some(inv) = (k * m).try_inverse() else {
            return None; // seen edge-on
        };
        let size = self.tag_size_m;
        let pattern = self.pattern(t.tag_id).cloned()?;
        let s = self.sensor.supersampling as usize;
        let step = 1.0 / s as f64;
        let wu = w as usize;
        let cell = size / f64::from(pattern.border_width);
        let half_total = 0.5 * cell * f64::from(pattern.total_width);
        for j in j0..=j1 {
            for i in i0..=i1 {
                let idx = j as usize * wu + i as usize;
                let background = self.radiance[idx];
                let mut sum = 0.0f32;
                for sj in 0..s {
                    for si in 0..s {
                        let u = i as f64 - 0.5 + (si as f64 + 0.5) * step;
                        let v = j as f64 - 0.5 + (sj as f64 + 0.5) * step;
                        let q = inv * Vector3::new(u, v, 1.0);
                        let (x, y) = (q.x / q.z, q.y / q.z);
                        sum += if x.abs() > half_plate || y.abs() > half_plate {
                            background
                        } else if x.abs() >= half_total || y.abs() >= half_total {
                            PLATE_GREY
                        } else {
                            let col = ((x + half_total) / cell) as u32;
                            let row = ((half_total - y) / cell) as u32;
                            pattern.grey(col, row)
                        };
                    }
                }
                self.radiance[idx] = sum / (s * s) as f32;
            }
        }
        Some(Rect {
            x0: i0 as usize,
            y0: j0 as usize,
            x1: i1 as usize + 1,
            y1: j1 as usize + 1,
        })
    }

    /// Exposure, blur, noise, quantisation of the pixels of `r`.
    fn finish(&mut self, r: &Rect) {
        let (w, h) = (self.intr.width_px as usize, self.intr.height_px as usize);
        let r = r.grown(0, w, h);
        if r.is_empty() {
            return;
        }
        let gain = self.sensor.exposure as f32;
        let k = &self.kernel;
        let kr = k.len() / 2;
        // Rows the vertical pass reads: the region's, and kr more above and below.
        let (ry0, ry1) = (r.y0.saturating_sub(kr), (r.y1 + kr).min(h));
        blur_rows(
            &self.radiance,
            &mut self.scratch,
            w,
            (ry0, ry1),
            (r.x0, r.x1),
            k,
        );
        let noise = self.sensor.noise_std as f32;
        let acc = &mut self.row[..r.x1 - r.x0];
        for y in r.y0..r.y1 {
            // Vertical pass a row at a time (taps in order: the sum is the whole render's).
            acc.fill(0.0);
            for (t, kv) in k.iter().enumerate() {
                let yy = (y + t).saturating_sub(kr).min(h - 1);
                let src = &self.scratch[yy * w + r.x0..yy * w + r.x1];
                for (a, s) in acc.iter_mut().zip(src) {
                    *a += kv * s;
                }
            }
            let out = &mut self.image.pixels[y * w + r.x0..y * w + r.x1];
            for (o, a) in out.iter_mut().zip(acc.iter()) {
                let n: f32 = if noise > 0.0 {
                    let z: f32 = StandardNormal.sample(&mut self.rng);
                    noise * z
                } else {
                    0.0
                };
                *o = (a * gain + n).round().clamp(0.0, 255.0) as u8;
            }
        }
    }
}

/// The floor: tiles of two greys in a checkerboard, each with a fixed texture of 2 cm cells
/// (a hash of the cell, so the same point always has the same grey).
fn floor_grey(x: f64, y: f64, tile_m: f64) -> f32 {
    let tx = (x / tile_m).floor() as i64;
    let ty = (y / tile_m).floor() as i64;
    let base = if (tx + ty).rem_euclid(2) == 0 {
        115.0
    } else {
        145.0
    };
    let cx = (x / 0.02).floor() as i64;
    let cy = (y / 0.02).floor() as i64;
    let hsh = (cx.wrapping_mul(0x9E37_79B9_7F4A_7C15_u64 as i64)
        ^ cy.wrapping_mul(0xC2B2_AE3D_27D4_EB4F_u64 as i64))
    .wrapping_mul(0x1656_67B1_9E37_79F9_u64 as i64);
    let u = ((hsh >> 40) & 0xFF) as f32 / 255.0; // in [0, 1]
    base + 24.0 * (u - 0.5)
}

/// A normalised Gaussian kernel of radius ⌈3σ⌉; `[1]` for σ = 0.
fn gaussian_kernel(sigma: f64) -> Vec<f32> {
    if sigma <= 0.0 {
        return vec![1.0];
    }
    let r = (3.0 * sigma).ceil() as i64;
    let k: Vec<f64> = (-r..=r)
        .map(|x| (-(x * x) as f64 / (2.0 * sigma * sigma)).exp())
        .collect();
    let sum: f64 = k.iter().sum();
    k.iter().map(|v| (v / sum) as f32).collect()
}

/// Horizontal pass over rows `[y0, y1)` and columns `[x0, x1)`, edges clamped.
fn blur_rows(
    src: &[f32],
    dst: &mut [f32],
    w: usize,
    (y0, y1): (usize, usize),
    (x0, x1): (usize, usize),
    k: &[f32],
) {
    let r = k.len() / 2;
    for y in y0..y1 {
        let row = &src[y * w..(y + 1) * w];
        for x in x0..x1 {
            let mut acc = 0.0;
            for (t, kv) in k.iter().enumerate() {
                let xx = (x + t).saturating_sub(r).min(w - 1);
                acc += kv * row[xx];
            }
            dst[y * w + x] = acc;
        }
    }
}
