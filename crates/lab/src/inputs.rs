//! Images a user gives the lab: PNG or JPEG files read with a bound on their
//! size and their pixels, into the vision crate's image type. Errors name the file.

use std::path::Path;

use glance_vision::Image;
use glance_vision::image::MAX_PIXELS;

use crate::{Context, LabError, Result, bail};

/// The largest image file read, in bytes.
pub const MAX_IMAGE_BYTES: u64 = 512 << 20;

/// Read a PNG or JPEG file into the model's image type.
pub fn load_image(path: &Path) -> Result<Image> {
    let name = path.display().to_string();
    let size = std::fs::metadata(path)
        .with_context(|| format!("{name}: cannot open the image"))?
        .len();
    if size > MAX_IMAGE_BYTES {
        bail!(
            "{name}: the file is {size} bytes, more than the {MAX_IMAGE_BYTES} an image may have"
        );
    }
    let bytes = std::fs::read(path).with_context(|| format!("{name}: cannot read the image"))?;
    decode_image(&name, &bytes, MAX_PIXELS)
}

/// Decode PNG or JPEG bytes into the model's image type, refusing images of
/// more than `max_pixels`; `name` names the image in every error.
pub fn decode_image(name: &str, bytes: &[u8], max_pixels: usize) -> Result<Image> {
    let reader = || {
        image::ImageReader::new(std::io::Cursor::new(bytes))
            .with_guessed_format()
            .with_context(|| format!("{name}: cannot read the image"))
    };
    let (w, h) = reader()?
        .into_dimensions()
        .map_err(|e| LabError::Refused(format!("{name}: not a readable PNG or JPEG image: {e}")))?;
    let (w, h) = (w as usize, h as usize);
    if w.saturating_mul(h) > max_pixels {
        bail!(
            "{name}: the image is {w}×{h}, more than the {max_pixels} pixels the saliency model accepts; scale it down first"
        );
    }
    let decoded = reader()?.decode().map_err(|e| {
        LabError::Refused(format!(
            "{name}: cannot decode the image (truncated or corrupt?): {e}"
        ))
    })?;
    let rgb = decoded.to_rgb8();
    Image::from_rgb8(w, h, rgb.as_raw()).map_err(|e| LabError::Refused(format!("{name}: {e}")))
}
