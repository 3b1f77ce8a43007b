//! Depth images from a LiDAR (`cotnav ingest bag --depth-from-cloud`): a scan projected into a
//! keyframe's camera with a z-buffer, for robots without a registered depth camera (RELLIS-3D's
//! Warthog, ENAV's Husky).
//!
//! The scan is moved to the keyframe's instant by the robot's motion between the two stamps
//! (`camera(t_image)_T_world · world_T_base(t_scan) · base_T_camera · camera_T_lidar`). A pixel
//! keeps its nearest point. On an organised scan (beams x columns) the point's depth is then
//! moved to the pixel's centre along the surface its grid neighbours span: a point lands
//! anywhere within its pixel, and on ground seen at a grazing angle the depth changes by tens of
//! centimetres across one pixel. Where the neighbours are missing or lie too far apart to span
//! one surface the point's own depth is kept.

use super::ros_msgs::CloudGrid;
use cotnav_data::camera::Camera;
use cotnav_data::images::Gray16Image;
use cotnav_data::pose::Pose;
use nalgebra::{Point3, Vector3};

/// A return of the scan: not NaN and not the (0, 0, 0) that drivers write for none.
fn returned(p: &[f32; 3]) -> bool {
    !p[0].is_nan() && *p != [0.0; 3]
}

/// The returns of `grid` moved into the world by `world_t_lidar`.
pub fn world_points<'a>(
    grid: &'a CloudGrid,
    world_t_lidar: &'a Pose,
) -> impl Iterator<Item = Point3<f64>> + 'a {
    grid.points
        .iter()
        .filter(|p| returned(p))
        .map(|p| world_t_lidar.transform_point(&Point3::new(p[0] as f64, p[1] as f64, p[2] as f64)))
}

/// The depth image of `grid` seen by `camera`, its points moved into the camera frame by
/// `camera_t_lidar`, and the count of pixels that received a point.
pub fn project_scan(
    camera: &Camera,
    camera_t_lidar: &Pose,
    grid: &CloudGrid,
) -> (Gray16Image, usize) {
    let (w, h) = (camera.width as usize, camera.height as usize);
    let local: Vec<Option<Point3<f64>>> = grid
        .points
        .iter()
        .map(|p| {
            returned(p).then(|| {
                camera_t_lidar.transform_point(&Point3::new(p[0] as f64, p[1] as f64, p[2] as f64))
            })
        })
        .collect();
    // Per pixel, the index of its nearest point.
    let mut nearest: Vec<Option<usize>> = vec![None; w * h];
    let mut nearest_z = vec![f64::INFINITY; w * h];
    for (k, q) in local.iter().enumerate() {
        let Some(q) = q else { continue };
        if !camera.depth_in_range(q.z) {
            continue;
        }
        let Some((u, v)) = camera.project(q) else {
            continue;
        };
        let (pu, pv) = (u.round(), v.round());
        if pu < 0.0 || pv < 0.0 || pu >= w as f64 || pv >= h as f64 {
            continue;
        }
        let i = pv as usize * w + pu as usize;
        if q.z < nearest_z[i] {
            nearest_z[i] = q.z;
            nearest[i] = Some(k);
        }
    }
    let mut raw = vec![0u16; w * h];
    let mut filled = 0;
    for (i, k) in nearest.iter().enumerate() {
        let Some(k) = *k else { continue };
        let (u, v) = ((i % w) as f64, (i / w) as f64);
        let z = at_pixel_centre(camera, grid, &local, k, u, v).unwrap_or(nearest_z[i]);
        if camera.depth_in_range(z) {
            raw[i] = camera.depth_raw(z);
            filled += 1;
        }
    }
    let image = Gray16Image::from_raw(camera.width, camera.height, raw).expect("image size");
    (image, filled)
}

/// The depth at the centre of pixel (u, v) on the plane through point `k` spanned by its grid
/// neighbours, if it has them on one surface with it.
fn at_pixel_centre(
    camera: &Camera,
    grid: &CloudGrid,
    local: &[Option<Point3<f64>>],
    k: usize,
    u: f64,
    v: f64,
) -> Option<f64> {
    if grid.height < 2 || grid.width < 3 {
        return None;
    }
    let (row, col) = (k / grid.width, k % grid.width);
    let q = local[k]?;
    let at = |r: usize, c: usize| local[r * grid.width + c];
    // Columns wrap around a full turn; rows do not.
    let left = at(row, (col + grid.width - 1) % grid.width);
    let right = at(row, (col + 1) % grid.width);
    let below = row.checked_sub(1).and_then(|r| at(r, col));
    let above = (row + 1 < grid.height).then(|| at(row + 1, col)).flatten();
    let span = |a: Option<Point3<f64>>, b: Option<Point3<f64>>| -> Option<Vector3<f64>> {
        match (a, b) {
            (Some(a), Some(b)) => Some(b - a),
            (Some(a), None) => Some(q - a),
            (None, Some(b)) => Some(b - q),
            (None, None) => None,
        }
    };
    let along_row = span(left, right)?;
    let across_rows = span(below, above)?;
    // Neighbours farther than this from the point do not lie on its surface (a depth edge);
    // beams a degree apart meet ground seen at grazing angles this far apart.
    let reach = 0.15 * q.coords.norm() + 0.05;
    let near = |n: Option<Point3<f64>>| n.is_none_or(|n| (n - q).norm() <= reach);
    if ![left, right, below, above].into_iter().all(near) {
        return None;
    }
    let normal = along_row.cross(&across_rows);
    let ray = camera.ray(u, v);
    let facing = normal.dot(&ray);
    if normal.norm() < 1e-12 || facing.abs() < 1e-3 * normal.norm() * ray.norm() {
        return None;
    }
    let z = normal.dot(&q.coords) / facing;
    // The pixel centre must lie within one grid step of the point along the surface.
    let hit = ray * z;
    let limit = along_row.norm().max(across_rows.norm());
    ((hit - q.coords).norm() <= limit && z > 0.0).then_some(z)
}

#[cfg(test)]
mod tests {
    use super::*;
    use cotnav_data::camera::Mounting;
    use nalgebra::UnitQuaternion;

    fn camera() -> Camera {
        Camera {
            width: 80,
            height: 60,
            fx: 48.0,
            fy: 48.0,
            cx: 39.5,
            cy: 29.5,
            depth_scale: 0.001,
            min_depth_m: 0.3,
            max_depth_m: 10.0,
            base_t_camera: Mounting::looking_forward([0.0, 0.0, 0.0], 0.0),
        }
    }

    /// An organised scan of the plane z = -height (sensor frame x forward, z up): `beams`
    /// evenly between `lo` and `hi` degrees, `columns` over a full turn.
    fn ground_scan(height: f64, beams: usize, columns: usize, lo: f64, hi: f64) -> CloudGrid {
        let mut points = Vec::new();
        for b in 0..beams {
            let el = (lo + (hi - lo) * b as f64 / (beams - 1) as f64).to_radians();
            for c in 0..columns {
                let az =
                    std::f64::consts::PI - 2.0 * std::f64::consts::PI * c as f64 / columns as f64;
                let d = Vector3::new(el.cos() * az.cos(), el.cos() * az.sin(), el.sin());
                points.push(if d.z < -1e-6 {
                    let p = d * (height / -d.z);
                    [p.x as f32, p.y as f32, p.z as f32]
                } else {
                    [0.0; 3]
                });
            }
        }
        CloudGrid {
            stamp: 0.0,
            height: beams,
            width: columns,
            points,
            colors: None,
        }
    }

    /// camera_T_lidar for a camera looking forward at the LiDAR's position, pitched down.
    fn camera_t_lidar(pitch_down: f64) -> Pose {
        Mounting::looking_forward([0.0, 0.0, 0.0], pitch_down)
            .pose()
            .inverse()
    }

    #[test]
    fn a_ground_scan_gives_the_ground_depth_at_pixel_centres() {
        let camera = camera();
        let height = 1.0;
        let pose = camera_t_lidar(30f64.to_radians());
        let grid = ground_scan(height, 64, 1024, -40.0, 0.0);
        let (depth, filled) = project_scan(&camera, &pose, &grid);
        assert!(filled > 200, "{filled} pixels filled");
        // The true depth at a pixel centre: the plane z = -height along its ray.
        let world_t_camera = pose.inverse();
        let mut errors = Vec::new();
        for (u, v, px) in depth.enumerate_pixels() {
            let Some(z) = camera.depth_m(px.0[0]) else {
                continue;
            };
            let d = world_t_camera.0.rotation * camera.ray(u as f64, v as f64);
            let truth = height / -d.z;
            errors.push((z - truth).abs());
        }
        errors.sort_by(f64::total_cmp);
        let median = errors[errors.len() / 2];
        let worst = errors[errors.len() * 95 / 100];
        assert!(median < 0.002, "median |error| {median} m");
        assert!(worst < 0.01, "95th percentile {worst} m");
    }

    #[test]
    fn the_nearest_point_wins_and_an_unorganised_cloud_keeps_its_depth() {
        let camera = camera();
        let pose = Pose::new(Vector3::zeros(), UnitQuaternion::identity());
        // Optical frame already: two points on the same pixel, and one alone.
        let grid = CloudGrid {
            stamp: 0.0,
            height: 1,
            width: 4,
            points: vec![[0.0, 0.0, 4.0], [0.0, 0.0, 2.5], [0.0; 3], [1.0, 0.0, 5.0]],
            colors: None,
        };
        let (depth, filled) = project_scan(&camera, &pose, &grid);
        assert_eq!(filled, 2);
        // (0, 0, z) projects to (cx, cy) = (39.5, 29.5), rounded to (40, 30).
        assert_eq!(depth.get_pixel(40, 30).0[0], 2500);
        // (1, 0, 5): u = 48 / 5 + 39.5 = 49.1 -> 49.
        assert_eq!(depth.get_pixel(49, 30).0[0], 5000);
        let empty = CloudGrid {
            points: vec![[0.0, 0.0, -3.0]; 4],
            ..grid
        };
        assert_eq!(
            project_scan(&camera, &pose, &empty).1,
            0,
            "behind the camera"
        );
    }
}
