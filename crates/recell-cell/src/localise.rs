//! The arm's localisation on the pack from one marker-camera image, the same
//! for the simulated camera and for images that arrive over ROS 2.

use recell_vision::map::{MapPoseParams, estimate_map_pose};
use recell_vision::{Detector, GrayImage};

use crate::cell::Cell;
use crate::error::LocaliseError;
use crate::types::{ImageLocalisation, Localisation};

/// Detects the markers in `image`, estimates the camera's pose on the pack
/// from the cell's marker map and camera intrinsics, and returns the pack in
/// the base frame (through the calibrated `base_from_camera`). The error
/// says why there is none: an image of another size than the camera
/// model's, too few markers (with the ids seen), a pose that does not fit.
pub fn localise_in_image(
    cell: &Cell,
    detector: &mut Detector,
    image: &GrayImage,
) -> Result<ImageLocalisation, LocaliseError> {
    let (w, h) = (cell.camera.width as usize, cell.camera.height as usize);
    if (image.width, image.height) != (w, h) {
        return Err(LocaliseError::ImageSize {
            width: image.width,
            height: image.height,
            model_width: w,
            model_height: h,
        });
    }
    let detections = detector.detect(image);
    let ids: Vec<u32> = detections.iter().map(|d| d.id).collect();
    let pose = match estimate_map_pose(&cell.markers, &cell.camera, &detections, &MapPoseParams::default()) {
        Ok(pose) => pose,
        Err(e) => return Err(LocaliseError::Pose { reason: e.to_string(), ids }),
    };
    Ok(ImageLocalisation {
        localisation: Localisation {
            base_from_pack: cell.base_from_camera() * pose.camera_from_pack,
            markers: pose.inliers.len(),
            rms_px: pose.rms_px,
        },
        ids,
    })
}
