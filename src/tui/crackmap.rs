//! Rasterisation of a [`CrackMap`] into a grid of terminal cells: the specimen's outline, the
//! loading strips, aggregate and mastic, and every broken bond at the place where it broke.
//!
//! A terminal cell is about twice as tall as it is wide, so one cell covers `w` metres across
//! and `2w` metres down; the specimen is scaled to the largest `w` that fits the grid. Each cell
//! is further split into the 2 x 4 dots of a braille character, which gives the outline and the
//! cracks a finer resolution than the cells when Unicode is available.

use crate::model::links::BondStatus;
use crate::model::material::Material;
use crate::protocol::CrackMap;

/// Height of a terminal cell divided by its width.
pub const CELL_ASPECT: f64 = 2.0;

/// What one cell of the map shows, from the most to the least important.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CellKind {
    /// At least one bond broke here; tension wins over shear when both did.
    Crack(BondStatus),
    Strip,
    Aggregate,
    Mastic,
    /// The specimen's circle passes through the cell, and no disc covers it.
    Outline,
    Empty,
}

/// The rasterised map: `height` rows of `width` cells, row 0 at the top.
#[derive(Debug, Clone, PartialEq)]
pub struct CrackGrid {
    pub width: usize,
    pub height: usize,
    pub cells: Vec<CellKind>,
    /// Braille dots of the cracks (for crack cells) or of the outline (for outline cells).
    pub dots: Vec<u8>,
}

/// Which characters draw the map.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Glyphs {
    Unicode,
    Ascii,
}

impl CrackGrid {
    pub fn kind(&self, col: usize, row: usize) -> CellKind {
        self.cells[row * self.width + col]
    }

    /// The character that draws cell (`col`, `row`).
    pub fn glyph(&self, col: usize, row: usize, glyphs: Glyphs) -> char {
        let index = row * self.width + col;
        let kind = self.cells[index];
        match glyphs {
            Glyphs::Unicode => match kind {
                CellKind::Crack(_) | CellKind::Outline => braille(self.dots[index]),
                CellKind::Strip => '█',
                CellKind::Aggregate => '▓',
                CellKind::Mastic => '░',
                CellKind::Empty => ' ',
            },
            Glyphs::Ascii => match kind {
                CellKind::Crack(BondStatus::BrokenShear) => 'x',
                CellKind::Crack(_) => 'X',
                CellKind::Strip => '=',
                CellKind::Aggregate => '#',
                CellKind::Mastic => '.',
                CellKind::Outline => 'o',
                CellKind::Empty => ' ',
            },
        }
    }
}

/// The braille character with the given dots (bit k = dot k + 1 of the Unicode braille block).
pub fn braille(dots: u8) -> char {
    char::from_u32(0x2800 + u32::from(dots)).unwrap_or(' ')
}

/// Bit of the braille dot in sub-column `sub_col` (0..2) and sub-row `sub_row` (0..4).
fn braille_bit(sub_col: usize, sub_row: usize) -> u8 {
    const BITS: [[u8; 4]; 2] = [[0x01, 0x02, 0x04, 0x40], [0x08, 0x10, 0x20, 0x80]];
    BITS[sub_col][sub_row]
}

/// Maps specimen coordinates (m) to grid positions.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Projection {
    /// Specimen coordinates of the top-left corner of the grid.
    pub left_m: f64,
    pub top_m: f64,
    /// Width of one cell (m); its height is `CELL_ASPECT` times that.
    pub cell_width_m: f64,
}

impl Projection {
    /// The projection that fits everything in `map` (discs and the specimen's circle) into a
    /// grid of `width` x `height` cells, centred.
    pub fn fit(map: &CrackMap, width: usize, height: usize) -> Projection {
        let r = map.disc_radius_m;
        let half = map.specimen_diameter_m / 2.0;
        let (cx, cy) = specimen_centre(map);
        let (mut x0, mut x1, mut y0, mut y1) = (cx - half, cx + half, cy - half, cy + half);
        for p in &map.positions {
            let (x, y) = (f64::from(p[0]), f64::from(p[1]));
            x0 = x0.min(x - r);
            x1 = x1.max(x + r);
            y0 = y0.min(y - r);
            y1 = y1.max(y + r);
        }
        let span_x = (x1 - x0).max(f64::MIN_POSITIVE);
        let span_y = (y1 - y0).max(f64::MIN_POSITIVE);
        let w = (span_x / width.max(1) as f64).max(span_y / (height.max(1) as f64 * CELL_ASPECT));
        Projection {
            left_m: (x0 + x1) / 2.0 - w * width as f64 / 2.0,
            top_m: (y0 + y1) / 2.0 + w * CELL_ASPECT * height as f64 / 2.0,
            cell_width_m: w,
        }
    }

    /// Position in cell units (column, row), fractional.
    pub fn to_grid(&self, x: f64, y: f64) -> (f64, f64) {
        (
            (x - self.left_m) / self.cell_width_m,
            (self.top_m - y) / (self.cell_width_m * CELL_ASPECT),
        )
    }

    /// Centre of cell (`col`, `row`) in specimen coordinates.
    pub fn cell_centre(&self, col: usize, row: usize) -> (f64, f64) {
        (
            self.left_m + (col as f64 + 0.5) * self.cell_width_m,
            self.top_m - (row as f64 + 0.5) * self.cell_width_m * CELL_ASPECT,
        )
    }
}

/// Centre of the specimen: the middle of the bounding box of its (non-steel) disc centres.
pub fn specimen_centre(map: &CrackMap) -> (f64, f64) {
    let mut bounds: Option<(f64, f64, f64, f64)> = None;
    for (p, m) in map.positions.iter().zip(&map.materials) {
        if *m == Material::Steel {
            continue;
        }
        let (x, y) = (f64::from(p[0]), f64::from(p[1]));
        bounds = Some(match bounds {
            None => (x, x, y, y),
            Some((a, b, c, d)) => (a.min(x), b.max(x), c.min(y), d.max(y)),
        });
    }
    bounds.map_or((0.0, 0.0), |(a, b, c, d)| ((a + b) / 2.0, (c + d) / 2.0))
}

/// Rasterises `map` into `width` x `height` cells.
pub fn rasterise(map: &CrackMap, width: usize, height: usize) -> CrackGrid {
    let mut grid = CrackGrid {
        width,
        height,
        cells: vec![CellKind::Empty; width * height],
        dots: vec![0; width * height],
    };
    if width == 0 || height == 0 {
        return grid;
    }
    let projection = Projection::fit(map, width, height);
    paint_materials(map, &projection, &mut grid);
    paint_outline(map, &projection, &mut grid);
    paint_cracks(map, &projection, &mut grid);
    grid
}

/// Gives every cell the material of most of the discs that touch it (steel, then aggregate,
/// win ties); a disc touches the cells its circle overlaps. A cell that holds the centre of a
/// steel disc is strip whatever the vote, so that the strips stay visible on a small grid,
/// where one cell spans far more specimen than strip.
fn paint_materials(map: &CrackMap, projection: &Projection, grid: &mut CrackGrid) {
    // Votes per cell for aggregate, mastic and steel.
    let mut votes = vec![[0u32; 3]; grid.width * grid.height];
    let r = map.disc_radius_m;
    let half_w = projection.cell_width_m / 2.0;
    let half_h = half_w * CELL_ASPECT;
    for (p, material) in map.positions.iter().zip(&map.materials) {
        let (x, y) = (f64::from(p[0]), f64::from(p[1]));
        let slot = *material as usize;
        let (c0, r0) = projection.to_grid(x - r, y + r);
        let (c1, r1) = projection.to_grid(x + r, y - r);
        for row in clamp_range(r0, r1, grid.height) {
            for col in clamp_range(c0, c1, grid.width) {
                // Distance from the disc's centre to the nearest point of the cell.
                let (qx, qy) = projection.cell_centre(col, row);
                let dx = ((x - qx).abs() - half_w).max(0.0);
                let dy = ((y - qy).abs() - half_h).max(0.0);
                if dx * dx + dy * dy < r * r {
                    votes[row * grid.width + col][slot] += 1;
                }
            }
        }
    }
    for (cell, v) in grid.cells.iter_mut().zip(&votes) {
        let [aggregate, mastic, steel] = *v;
        *cell = if steel > 0 && steel >= aggregate.max(mastic) {
            CellKind::Strip
        } else if aggregate > 0 && aggregate >= mastic {
            CellKind::Aggregate
        } else if mastic > 0 {
            CellKind::Mastic
        } else {
            CellKind::Empty
        };
    }
    for (p, material) in map.positions.iter().zip(&map.materials) {
        if *material != Material::Steel {
            continue;
        }
        let (col, row) = projection.to_grid(f64::from(p[0]), f64::from(p[1]));
        if let Some(index) = cell_index(grid, col, row) {
            grid.cells[index] = CellKind::Strip;
        }
    }
}

/// The half-open range of cell indices `[floor(a), floor(b)]` clipped to `0..len`.
fn clamp_range(a: f64, b: f64, len: usize) -> std::ops::Range<usize> {
    let lo = a.min(b).floor().max(0.0);
    let hi = (a.max(b).floor() + 1.0).min(len as f64);
    if hi <= lo {
        return 0..0;
    }
    lo as usize..hi as usize
}

fn cell_index(grid: &CrackGrid, col: f64, row: f64) -> Option<usize> {
    if col < 0.0 || row < 0.0 {
        return None;
    }
    let (c, r) = (col.floor() as usize, row.floor() as usize);
    (c < grid.width && r < grid.height).then(|| r * grid.width + c)
}

/// Dot position (cell index, braille bit) of the point at grid position (`col`, `row`).
fn dot_at(grid: &CrackGrid, col: f64, row: f64) -> Option<(usize, u8)> {
    let index = cell_index(grid, col, row)?;
    let sub_col = (((col - col.floor()) * 2.0) as usize).min(1);
    let sub_row = (((row - row.floor()) * 4.0) as usize).min(3);
    Some((index, braille_bit(sub_col, sub_row)))
}

/// Draws the specimen's circle in the cells no disc covers.
fn paint_outline(map: &CrackMap, projection: &Projection, grid: &mut CrackGrid) {
    let (cx, cy) = specimen_centre(map);
    let radius = map.specimen_diameter_m / 2.0;
    // Enough points that neighbouring ones fall in the same or adjacent dots.
    let dot_m = projection.cell_width_m / 2.0;
    let points = ((std::f64::consts::TAU * radius / dot_m).ceil() as usize * 2).max(16);
    for k in 0..points {
        let angle = std::f64::consts::TAU * k as f64 / points as f64;
        let (x, y) = (cx + radius * angle.cos(), cy + radius * angle.sin());
        let (col, row) = projection.to_grid(x, y);
        if let Some((index, bit)) = dot_at(grid, col, row) {
            if matches!(grid.cells[index], CellKind::Empty | CellKind::Outline) {
                grid.cells[index] = CellKind::Outline;
                grid.dots[index] |= bit;
            }
        }
    }
}

/// Marks the cell and dot at the midpoint of every broken bond.
fn paint_cracks(map: &CrackMap, projection: &Projection, grid: &mut CrackGrid) {
    for (&(i, j), status) in map.bonds.iter().zip(&map.bond_status) {
        if *status == BondStatus::Intact {
            continue;
        }
        let (Some(a), Some(b)) = (map.positions.get(i as usize), map.positions.get(j as usize))
        else {
            continue;
        };
        let x = (f64::from(a[0]) + f64::from(b[0])) / 2.0;
        let y = (f64::from(a[1]) + f64::from(b[1])) / 2.0;
        let (col, row) = projection.to_grid(x, y);
        let Some((index, bit)) = dot_at(grid, col, row) else {
            continue;
        };
        grid.cells[index] = match grid.cells[index] {
            CellKind::Crack(BondStatus::BrokenTension) => {
                CellKind::Crack(BondStatus::BrokenTension)
            }
            CellKind::Crack(_) => CellKind::Crack(*status),
            _ => {
                grid.dots[index] = 0;
                CellKind::Crack(*status)
            }
        };
        grid.dots[index] |= bit;
    }
}
