//! The point cloud as an occluder of the path ribbon (optional, `cloud_occlusion`): ribbon
//! pixels behind a cloud point are dropped even where the depth image has no return or missed a
//! thin obstacle.

use super::ribbon::DepthTolerance;
use cotnav_data::camera::Camera;
use cotnav_data::pose::Pose;
use cotnav_data::PointCloud;
use nalgebra::Point3;
use std::collections::HashMap;

/// Every cloud point, indexed in 1 m cells.
#[derive(Debug, Clone, Default)]
pub struct CloudOccluder {
    cells: HashMap<(i32, i32), Vec<[f32; 3]>>,
}

impl CloudOccluder {
    /// Indexes `cloud`.
    pub fn new(cloud: &PointCloud) -> Self {
        let mut cells: HashMap<(i32, i32), Vec<[f32; 3]>> = HashMap::new();
        for p in &cloud.points {
            cells
                .entry((p[0].floor() as i32, p[1].floor() as i32))
                .or_default()
                .push(*p);
        }
        CloudOccluder { cells }
    }

    /// Writes into `depth` (one value per pixel) the nearest optical depth of the cloud points
    /// within `max_range_m` of the camera, each splatted over its projected `radius_m`
    /// (infinity where none).
    pub fn depth_buffer(
        &self,
        camera: &Camera,
        world_t_camera: &Pose,
        radius_m: f64,
        max_range_m: f64,
        depth: &mut [f32],
    ) {
        depth.fill(f32::INFINITY);
        let eye = world_t_camera.translation();
        let (w, h) = (camera.width as i64, camera.height as i64);
        let reach = max_range_m.ceil() as i32;
        let (cx, cy) = (eye.x.floor() as i32, eye.y.floor() as i32);
        for gy in cy - reach..=cy + reach {
            for gx in cx - reach..=cx + reach {
                let Some(points) = self.cells.get(&(gx, gy)) else {
                    continue;
                };
                for p in points {
                    let world = Point3::new(p[0] as f64, p[1] as f64, p[2] as f64);
                    let Some((u, v, z)) = camera.project_world(world_t_camera, &world) else {
                        continue;
                    };
                    if z > max_range_m || z < camera.min_depth_m {
                        continue;
                    }
                    let r = (camera.fx * radius_m / z).max(0.5);
                    for pv in ((v - r).ceil() as i64).max(0)..=((v + r).floor() as i64).min(h - 1) {
                        for pu in
                            ((u - r).ceil() as i64).max(0)..=((u + r).floor() as i64).min(w - 1)
                        {
                            let d = &mut depth[(pv * w + pu) as usize];
                            *d = d.min(z as f32);
                        }
                    }
                }
            }
        }
    }
}

/// Keeps the ribbon pixels (index, COT) whose ribbon depth `ribbon_depth[index]` is not behind
/// the cloud depth there by more than `tolerance`.
pub fn unoccluded(
    pixels: Vec<(usize, f32)>,
    ribbon_depth: &[f32],
    cloud_depth: &[f32],
    tolerance: DepthTolerance,
) -> Vec<(usize, f32)> {
    pixels
        .into_iter()
        .filter(|&(i, _)| {
            let (r, c) = (ribbon_depth[i] as f64, cloud_depth[i] as f64);
            !c.is_finite() || r <= c + tolerance.at(c)
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use cotnav_data::camera::Mounting;

    #[test]
    fn ribbon_pixels_behind_cloud_points_are_dropped() {
        let camera = Camera {
            width: 40,
            height: 30,
            fx: 20.0,
            fy: 20.0,
            cx: 19.5,
            cy: 14.5,
            depth_scale: 0.001,
            min_depth_m: 0.1,
            max_depth_m: 10.0,
            base_t_camera: Mounting::looking_forward([0.0, 0.0, 0.0], 0.0),
        };
        let world_t_camera = camera.base_t_camera.pose();
        // A wall of points 2 m ahead (world x = 2), 1 m wide (y in [-0.5, 0.5]), 1 m tall.
        let mut cloud = PointCloud::default();
        for i in 0..=20 {
            for j in 0..=20 {
                cloud
                    .points
                    .push([2.0, -0.5 + i as f32 * 0.05, -0.5 + j as f32 * 0.05]);
            }
        }
        let occluder = CloudOccluder::new(&cloud);
        let mut depth = vec![0.0; 40 * 30];
        occluder.depth_buffer(&camera, &world_t_camera, 0.03, 10.0, &mut depth);
        let centre = 14 * 40 + 19;
        assert!((depth[centre] - 2.0).abs() < 1e-6, "{}", depth[centre]);
        assert!(
            depth[0].is_infinite(),
            "the wall covers ±5 pixels around the centre only"
        );
        let tolerance = DepthTolerance {
            base_m: 0.05,
            quadratic_per_m: 0.005,
        };
        let mut ribbon_depth = vec![4.0; 40 * 30];
        ribbon_depth[centre + 1] = 1.5;
        let kept = unoccluded(
            vec![(centre, 1.0), (centre + 1, 1.0), (0, 1.0)],
            &ribbon_depth,
            &depth,
            tolerance,
        );
        assert_eq!(
            kept.iter().map(|k| k.0).collect::<Vec<_>>(),
            vec![centre + 1, 0]
        );
    }
}
