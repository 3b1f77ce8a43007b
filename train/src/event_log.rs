//! TensorBoard event files of a run (tensorboard-rs's writer): scalars, and images written with
//! their true height and width (tensorboard-rs's own `add_image` takes HWC bytes but swaps the
//! two in the image's metadata, so images are encoded here).

use image::codecs::png::PngEncoder;
use image::ImageEncoder;
use protobuf::RepeatedField;
use std::path::Path;
use tensorboard_proto::summary::{Summary, Summary_Image, Summary_Value};
use tensorboard_rs::summary_writer::FileWriter;

/// An open event log in a folder.
pub struct EventLog {
    writer: FileWriter,
}

impl std::fmt::Debug for EventLog {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("EventLog").finish_non_exhaustive()
    }
}

impl EventLog {
    /// Opens a new event file in `dir`.
    pub fn new(dir: &Path) -> Self {
        EventLog {
            writer: FileWriter::new(dir),
        }
    }

    /// Logs a scalar at `step`.
    pub fn scalar(&mut self, tag: &str, value: f32, step: usize) {
        self.writer
            .add_summary(tensorboard_rs::summary::scalar(tag, value), step);
    }

    /// Logs an RGB image (`width` x `height`, HWC bytes) at `step`.
    pub fn image(&mut self, tag: &str, rgb: &[u8], width: u32, height: u32, step: usize) {
        let mut png = Vec::new();
        PngEncoder::new(&mut png)
            .write_image(rgb, width, height, image::ExtendedColorType::Rgb8)
            .expect("an RGB buffer of its size encodes");
        let mut picture = Summary_Image::new();
        picture.set_height(height as i32);
        picture.set_width(width as i32);
        picture.set_colorspace(3);
        picture.set_encoded_image_string(png);
        let mut value = Summary_Value::new();
        value.set_tag(tag.to_string());
        value.set_image(picture);
        let mut summary = Summary::new();
        summary.set_value(RepeatedField::from(vec![value]));
        self.writer.add_summary(summary, step);
    }

    /// Writes buffered events to disk.
    pub fn flush(&mut self) {
        self.writer.flush();
    }
}
