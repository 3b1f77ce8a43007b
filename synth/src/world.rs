//! The synthetic world: terrain plus obstacles, generated around a route, with a spatial index
//! of the obstacles and the world's true BEV COT raster.

use super::locomotion::Locomotion;
use super::obstacle::{Primitive, Shape};
use super::route::{terrain_seeking_waypoints, Route};
use super::terrain::{Band, Grid, Layout, Patches, Relief, Terrain};
use cotnav_data::gt::Surface;
use cotnav_data::seed::hash;
use nalgebra::{Point3, Vector3};
use rand::Rng;
use rayon::prelude::*;
use std::f64::consts::{PI, TAU};

/// What an obstacle is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ObstacleKind {
    /// Trunk and crown.
    Tree,
    /// A boulder.
    Rock,
    /// A bush.
    Bush,
    /// A garden wall.
    Wall,
    /// A low curb along paved ground (only in worlds with a mode that climbs it).
    Curb,
}

/// Parameters of world generation.
#[derive(Debug, Clone, PartialEq)]
pub struct WorldParams {
    /// Length of the route to lay out.
    pub route_length_m: f64,
    /// Terrain generated around the route's bounding box.
    pub margin_m: f64,
    /// Resolution of the terrain-class cache.
    pub class_resolution_m: f64,
    /// Obstacles per square metre away from the route.
    pub obstacle_density: f64,
    /// Free corridor either side of the route centre line.
    pub clearance_m: f64,
    /// Relief amplitude.
    pub relief_m: f64,
}

/// The synthetic world.
#[derive(Debug, Clone)]
pub struct World {
    /// Ground.
    pub terrain: Terrain,
    /// Obstacles as primitives, with their kind.
    pub obstacles: Vec<(ObstacleKind, Vec<Primitive>)>,
    primitives: Vec<Primitive>,
    index: ObstacleIndex,
}

#[derive(Debug, Clone)]
struct ObstacleIndex {
    grid: Grid,
    cells: Vec<Vec<u32>>,
}

impl ObstacleIndex {
    fn new(grid: Grid, primitives: &[Primitive]) -> Self {
        let mut cells = vec![Vec::new(); grid.rows * grid.cols];
        for (i, p) in primitives.iter().enumerate() {
            let (c, r) = p.shape.bounding_sphere();
            let (r0, c0) = grid.clamped_cell(c.x - r, c.y - r);
            let (r1, c1) = grid.clamped_cell(c.x + r, c.y + r);
            for row in r0..=r1 {
                for col in c0..=c1 {
                    cells[row * grid.cols + col].push(i as u32);
                }
            }
        }
        ObstacleIndex { grid, cells }
    }

    fn cell(&self, x: f64, y: f64) -> usize {
        let (row, col) = self.grid.clamped_cell(x, y);
        row * self.grid.cols + col
    }

    fn near(&self, x: f64, y: f64) -> &[u32] {
        &self.cells[self.cell(x, y)]
    }
}

impl World {
    /// A world from its parts.
    pub fn new(terrain: Terrain, obstacles: Vec<(ObstacleKind, Vec<Primitive>)>) -> Self {
        let primitives: Vec<Primitive> = obstacles
            .iter()
            .flat_map(|(_, p)| p.iter().copied())
            .collect();
        let g = terrain.grid();
        let index_grid = Grid::covering(g.origin, g.max(), 2.0);
        let index = ObstacleIndex::new(index_grid, &primitives);
        World {
            terrain,
            obstacles,
            primitives,
            index,
        }
    }

    /// Every obstacle primitive.
    pub fn primitives(&self) -> &[Primitive] {
        &self.primitives
    }

    /// Whether the segment from `p` towards `dir` (unit) over `length_m` hits an obstacle
    /// (a shadow ray towards the sun).
    pub fn occluded(&self, p: &Point3<f64>, dir: &Vector3<f64>, length_m: f64) -> bool {
        let step = self.index.grid.resolution_m * 0.5;
        let horizontal = dir.x.hypot(dir.y).max(1e-9);
        let reach = (length_m * horizontal).min(length_m);
        let steps = (reach / step).ceil() as usize + 1;
        let mut last = usize::MAX;
        for i in 0..=steps {
            let f = (i as f64 * step / horizontal).min(length_m);
            let q = p + dir * f;
            let cell = self.index.cell(q.x, q.y);
            if cell == last {
                continue;
            }
            last = cell;
            for &k in &self.index.cells[cell] {
                if self.primitives[k as usize]
                    .shape
                    .intersect(p, dir, 1e-3, length_m)
                    .is_some()
                {
                    return true;
                }
            }
        }
        false
    }

    /// Whether a robot whose top is `top_above_ground_m` above the ground cannot stand at (x, y).
    pub fn blocked(&self, x: f64, y: f64, top_above_ground_m: f64) -> bool {
        let z_top = self.terrain.height(x, y) + top_above_ground_m;
        self.index
            .near(x, y)
            .iter()
            .any(|&k| self.primitives[k as usize].shape.blocks(x, y, z_top))
    }

    /// The world's true BEV rasters over `grid` for `mode`: COT per cell (where an obstacle
    /// blocks a robot of height `top_above_ground_m`, the mode's COT of the obstacle, which is
    /// `non_traversable_cot` unless the mode climbs it) and the surface index per cell.
    pub fn true_rasters(
        &self,
        grid: &Grid,
        top_above_ground_m: f64,
        non_traversable_cot: f64,
        mode: Locomotion,
    ) -> (Vec<f32>, Vec<u8>) {
        let classes = self.surface_raster(grid, top_above_ground_m);
        (cot_raster(&classes, mode, non_traversable_cot), classes)
    }

    /// The surface per cell of `grid` (its [`Surface::index`]): that of the obstacle blocking a
    /// robot of height `top_above_ground_m`, else the ground's; the same for every mode.
    pub fn surface_raster(&self, grid: &Grid, top_above_ground_m: f64) -> Vec<u8> {
        (0..grid.rows)
            .into_par_iter()
            .flat_map_iter(|row| {
                (0..grid.cols).map(move |col| {
                    let (x, y) = grid.cell_centre(row, col);
                    let z_top = self.terrain.height(x, y) + top_above_ground_m;
                    self.index
                        .near(x, y)
                        .iter()
                        .map(|&k| self.primitives[k as usize])
                        .find(|p| p.shape.blocks(x, y, z_top))
                        .map(|p| p.surface)
                        .unwrap_or_else(|| self.terrain.layout.surface_at(x, y))
                        .index()
                })
            })
            .collect()
    }

    /// This world with low curbs added along the paved ground `route` follows: where the
    /// route is on asphalt or concrete, on either side, a 1.5-3.5 m curb 15 cm high at the
    /// band's edge, parallel to the route, when the edge is at least the clearance away from the
    /// route and clear of other obstacles; about half the places are left open.
    pub fn with_curbs(self, rng: &mut impl Rng, route: &Route, params: &WorldParams) -> World {
        const HEIGHT_M: f64 = 0.18;
        let paved = |x: f64, y: f64| {
            matches!(
                self.terrain.layout.surface_at(x, y),
                Surface::Asphalt | Surface::Concrete
            )
        };
        let mut obstacles = self.obstacles.clone();
        let mut centres: Vec<([f64; 2], f64)> = self
            .primitives
            .iter()
            .map(|p| {
                let (c, r) = p.shape.bounding_sphere();
                ([c.x, c.y], r)
            })
            .collect();
        let mut s = 2.0;
        while s < route.length_m() - 2.0 {
            let [x, y] = route.position(s);
            let h = route.heading(s);
            s += rng.random_range(3.0..6.0);
            if !paved(x, y) {
                continue;
            }
            for side in [1.0, -1.0] {
                let open = rng.random_bool(0.5);
                let length = rng.random_range(1.5..3.5);
                let (nx, ny) = (-h.sin() * side, h.cos() * side);
                let Some(edge) = (1..60)
                    .map(|i| i as f64 * 0.1)
                    .find(|&d| !paved(x + d * nx, y + d * ny))
                else {
                    continue;
                };
                let (cx, cy) = (x + edge * nx, y + edge * ny);
                let reach = length / 2.0;
                let clear = centres
                    .iter()
                    .all(|(c, r)| (c[0] - cx).hypot(c[1] - cy) > r + reach + 0.3);
                if open || edge < params.clearance_m + 0.1 || !clear {
                    continue;
                }
                let ground = self.terrain.height(cx, cy);
                obstacles.push((
                    ObstacleKind::Curb,
                    vec![Primitive {
                        shape: Shape::Cuboid {
                            centre: [cx, cy, ground + HEIGHT_M / 2.0 - 0.05],
                            half: [reach, 0.08, HEIGHT_M / 2.0 + 0.05],
                            yaw: h,
                        },
                        surface: Surface::Curb,
                    }],
                ));
                centres.push(([cx, cy], reach));
            }
        }
        World::new(self.terrain, obstacles)
    }
}

/// The COT raster of `mode` from a [`World::surface_raster`]: the mode's COT of each cell's
/// surface (`non_traversable_cot` where the mode cannot cross it).
pub fn cot_raster(classes: &[u8], mode: Locomotion, non_traversable_cot: f64) -> Vec<f32> {
    classes
        .iter()
        .map(|&c| {
            let surface = Surface::from_index(c).expect("a surface index");
            mode.cot(surface, non_traversable_cot) as f32
        })
        .collect()
}

/// Generates a world and the route through it from `rng`.
pub fn generate(rng: &mut impl Rng, params: &WorldParams) -> (World, Route) {
    let seed: u64 = rng.random();
    let relief = Relief::random(rng, params.relief_m, 0.08);
    let patch_scale = rng.random_range(12.0..22.0);
    let mut layout = Layout {
        base: Surface::ShortGrass,
        patches: [Surface::TallGrass, Surface::Dirt, Surface::Gravel]
            .iter()
            .enumerate()
            .map(|(i, &surface)| Patches {
                surface,
                scale_m: patch_scale * rng.random_range(0.7..1.3),
                threshold: rng.random_range(0.12..0.22),
                seed: hash(seed, i as i64, 1),
            })
            .collect(),
        bands: Vec::new(),
        warp_m: 1.5,
        seed: hash(seed, 0, 2),
    };
    let waypoints = terrain_seeking_waypoints(rng, &layout, params.route_length_m);
    let route = Route::through(&waypoints);
    let roads = 1 + (route.length_m() / 60.0) as usize;
    let paths = 1 + (route.length_m() / 35.0) as usize;
    for i in 0..roads + paths {
        let road = i < roads;
        let s = rng.random_range(0.15..0.85) * route.length_m();
        let p = route.position(s);
        let along = rng.random_bool(0.4);
        let angle = route.heading(s)
            + if along {
                rng.random_range(-0.03..0.03)
            } else {
                rng.random_range(0.5..PI - 0.5)
            };
        let lateral = if along {
            rng.random_range(-0.3..0.3)
        } else {
            0.0
        };
        layout.bands.push(Band {
            origin: [p[0] - lateral * angle.sin(), p[1] + lateral * angle.cos()],
            direction: [angle.cos(), angle.sin()],
            width_m: if road {
                rng.random_range(4.0..6.0)
            } else {
                rng.random_range(2.0..3.0)
            },
            surface: if road {
                Surface::Asphalt
            } else {
                Surface::Concrete
            },
            wiggles: (0..2)
                .map(|_| {
                    (
                        if along {
                            rng.random_range(0.05..0.3)
                        } else {
                            rng.random_range(0.3..2.0)
                        },
                        TAU / rng.random_range(20.0..60.0),
                        rng.random_range(0.0..TAU),
                    )
                })
                .collect(),
            edge_noise_m: if road { 0.03 } else { 0.05 },
            seed: hash(seed, i as i64, 3),
        });
    }
    let (lo, hi) = route.bounds();
    let m = params.margin_m;
    let grid = Grid::covering(
        [(lo[0] - m).floor(), (lo[1] - m).floor()],
        [(hi[0] + m).ceil(), (hi[1] + m).ceil()],
        params.class_resolution_m,
    );
    let terrain = Terrain::new(relief, layout, grid);
    let obstacles = place_obstacles(rng, &terrain, &route, params);
    (World::new(terrain, obstacles), route)
}

fn place_obstacles(
    rng: &mut impl Rng,
    terrain: &Terrain,
    route: &Route,
    params: &WorldParams,
) -> Vec<(ObstacleKind, Vec<Primitive>)> {
    let route_points = route.samples(0.25);
    let route_index = Grid::covering(terrain.grid().origin, terrain.grid().max(), 2.0);
    let mut buckets = vec![Vec::new(); route_index.rows * route_index.cols];
    for p in &route_points {
        let (r, c) = route_index.clamped_cell(p[0], p[1]);
        buckets[r * route_index.cols + c].push(*p);
    }
    let distance_to_route = |x: f64, y: f64| {
        let (r, c) = route_index.clamped_cell(x, y);
        let mut best = f64::INFINITY;
        for dr in -3i64..=3 {
            for dc in -3i64..=3 {
                let (rr, cc) = (r as i64 + dr, c as i64 + dc);
                if rr < 0
                    || cc < 0
                    || rr >= route_index.rows as i64
                    || cc >= route_index.cols as i64
                {
                    continue;
                }
                for p in &buckets[rr as usize * route_index.cols + cc as usize] {
                    best = best.min((p[0] - x).hypot(p[1] - y));
                }
            }
        }
        best
    };
    let (min, max) = (terrain.grid().origin, terrain.grid().max());
    let area = (max[0] - min[0]) * (max[1] - min[1]);
    let target = (area * params.obstacle_density) as usize;
    let mut placed: Vec<([f64; 2], f64, ObstacleKind, Vec<Primitive>)> = Vec::new();
    let mut attempts = 0;
    while placed.len() < target && attempts < target * 30 {
        attempts += 1;
        let (x, y) = if rng.random_bool(0.5) {
            let s = rng.random_range(0.0..route.length_m());
            let p = route.position(s);
            let h = route.heading(s)
                + if rng.random_bool(0.5) {
                    PI / 2.0
                } else {
                    -PI / 2.0
                };
            let d = rng.random_range(params.clearance_m..params.clearance_m + 6.0);
            (p[0] + d * h.cos(), p[1] + d * h.sin())
        } else {
            (
                rng.random_range(min[0]..max[0]),
                rng.random_range(min[1]..max[1]),
            )
        };
        let kind = match rng.random_range(0..20) {
            0..=6 => ObstacleKind::Tree,
            7..=11 => ObstacleKind::Bush,
            12..=17 => ObstacleKind::Rock,
            _ => ObstacleKind::Wall,
        };
        let ground = terrain.height(x, y);
        let yaw = rng.random_range(0.0..TAU);
        let (radius, primitives) = match kind {
            ObstacleKind::Tree => {
                let trunk = rng.random_range(0.12..0.25);
                let height = rng.random_range(2.0..3.5);
                let crown = rng.random_range(0.9..1.8);
                (
                    trunk,
                    vec![
                        Primitive {
                            shape: Shape::Cylinder {
                                centre: [x, y],
                                radius: trunk,
                                z0: ground - 0.3,
                                z1: ground + height,
                            },
                            surface: Surface::Bark,
                        },
                        Primitive {
                            shape: Shape::Ellipsoid {
                                centre: [x, y, ground + height + crown * 0.5],
                                radii: [crown, crown * rng.random_range(0.8..1.0), crown * 0.9],
                                yaw,
                            },
                            surface: Surface::Foliage,
                        },
                    ],
                )
            }
            ObstacleKind::Bush => {
                let r = rng.random_range(0.5..1.0);
                (
                    r,
                    vec![Primitive {
                        shape: Shape::Ellipsoid {
                            centre: [x, y, ground + r * 0.7],
                            radii: [
                                r,
                                r * rng.random_range(0.7..1.0),
                                r * rng.random_range(0.8..1.1),
                            ],
                            yaw,
                        },
                        surface: Surface::Foliage,
                    }],
                )
            }
            ObstacleKind::Rock => {
                let r = rng.random_range(0.4..0.9);
                let h = rng.random_range(0.7..1.1);
                (
                    r,
                    vec![Primitive {
                        shape: Shape::Ellipsoid {
                            centre: [x, y, ground + h * 0.35],
                            radii: [r, r * rng.random_range(0.6..1.0), h],
                            yaw,
                        },
                        surface: Surface::Rock,
                    }],
                )
            }
            ObstacleKind::Wall => {
                let length = rng.random_range(3.0..8.0);
                let height = rng.random_range(1.0..1.8);
                (
                    length / 2.0,
                    vec![Primitive {
                        shape: Shape::Cuboid {
                            centre: [x, y, ground + height / 2.0 - 0.2],
                            half: [length / 2.0, 0.15, height / 2.0 + 0.2],
                            yaw,
                        },
                        surface: Surface::Wall,
                    }],
                )
            }
            ObstacleKind::Curb => unreachable!("curbs are placed by World::with_curbs"),
        };
        let footprint_points: Vec<(f64, f64)> = match kind {
            ObstacleKind::Wall => (-4..=4)
                .map(|i| {
                    let f = i as f64 / 4.0 * radius;
                    (x + f * yaw.cos(), y + f * yaw.sin())
                })
                .collect(),
            _ => vec![(x, y)],
        };
        let reach = if kind == ObstacleKind::Wall {
            0.2
        } else {
            radius
        };
        if footprint_points
            .iter()
            .any(|&(px, py)| distance_to_route(px, py) < params.clearance_m + reach)
        {
            continue;
        }
        let on_band = footprint_points.iter().any(|&(px, py)| {
            matches!(
                terrain.layout.surface_at(px, py),
                Surface::Asphalt | Surface::Concrete
            )
        });
        if on_band {
            continue;
        }
        if placed
            .iter()
            .any(|(c, r, _, _)| (c[0] - x).hypot(c[1] - y) < r + radius + 0.5)
        {
            continue;
        }
        placed.push(([x, y], radius, kind, primitives));
    }
    placed.into_iter().map(|(_, _, k, p)| (k, p)).collect()
}
