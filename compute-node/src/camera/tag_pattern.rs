//! The printed pattern of a tag, as the AprilTag library itself draws it
//! (`apriltag_to_image` of the tag36h11 family), so the renderer and the detector agree on the
//! code by construction.

use apriltag_sys as sys;

use super::imaging::TAG36H11_CODES;

/// A tag's cells, row 0 at the top: 0 black, 255 white, the white outer ring included.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct TagPattern {
    /// Cells per side, white ring included (10 for tag36h11).
    pub total_width: u32,
    /// Cells per side of the black square (8 for tag36h11): the tag size spans these.
    pub border_width: u32,
    cells: Vec<u8>,
}

impl TagPattern {
    /// The pattern of tag36h11 id `tag_id`; `None` past the family's 587 codes.
    pub fn tag36h11(tag_id: u32) -> Option<Self> {
        if tag_id >= TAG36H11_CODES {
            return None;
        }
        // SAFETY: the family and the image are created and destroyed here; the image's
        // buffer holds `stride × height` bytes and is read within its width and height.
        unsafe {
            let fam = sys::tag36h11_create();
            if fam.is_null() {
                return None;
            }
            let total_width = (*fam).total_width;
            let border_width = (*fam).width_at_border;
            let im = sys::apriltag_to_image(fam, tag_id as i32);
            let out = if im.is_null() {
                None
            } else {
                let (w, h, stride) = ((*im).width, (*im).height, (*im).stride);
                let mut cells = Vec::with_capacity((w * h) as usize);
                for y in 0..h {
                    let row = std::slice::from_raw_parts(
                        (*im).buf.add((y * stride) as usize),
                        w as usize,
                    );
                    cells.extend_from_slice(row);
                }
                sys::image_u8_destroy(im);
                (w == total_width && h == total_width && total_width > 0).then_some(Self {
                    total_width: total_width as u32,
                    border_width: border_width as u32,
                    cells,
                })
            };
            sys::tag36h11_destroy(fam);
            out
        }
    }

    /// Grey level of cell (`col`, `row`), clamped to the pattern.
    #[inline]
    pub fn grey(&self, col: u32, row: u32) -> f32 {
        let n = self.total_width - 1;
        let (c, r) = (col.min(n), row.min(n));
        // Black and white as a printed tag under the floor's light: not 0 and 255.
        if self.cells[(r * self.total_width + c) as usize] > 127 {
            220.0
        } else {
            25.0
        }
    }
}
