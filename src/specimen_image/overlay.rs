//! The picture a user checks a specimen on before running it: on the left the face image with
//! its segmentation over it (each particle tinted in its own colour with a white outline,
//! voids red, the specimen's circle yellow), on the right the lattice specimen built from it
//! (each disc in the colour of the particle it belongs to, mastic brown, voids red). A
//! specimen drawn from the gradation has the right half only.

use image::{Rgb, RgbImage};
use imageproc::drawing::{draw_filled_circle_mut, draw_hollow_circle_mut};

use crate::model::params::ModelParams;
use crate::model::specimen::{in_outline, specimen_lattice, Site, Specimen};

use super::lattice::pixel_at;
use super::{Face, Label};

/// Side of each half of the picture (pixels).
pub const PANEL_PX: u32 = 640;
const WHITE: Rgb<u8> = Rgb([255, 255, 255]);
const VOID: [u8; 3] = [225, 30, 30];
const MASTIC: [u8; 3] = [110, 88, 66];

/// A distinct bright colour for particle `k` (hues a golden angle apart).
pub fn particle_colour(k: u32) -> [u8; 3] {
    let hue = (f64::from(k) * 0.618_033_988_75).fract() * 6.0;
    let (s, v) = (0.6, 0.95);
    let f = hue.fract();
    let (p, q, t) = (v * (1.0 - s), v * (1.0 - s * f), v * (1.0 - s * (1.0 - f)));
    let rgb = match hue as u32 {
        0 => [v, t, p],
        1 => [q, v, p],
        2 => [p, v, t],
        3 => [p, q, v],
        4 => [t, p, v],
        _ => [v, p, q],
    };
    rgb.map(|c| (255.0 * c).round() as u8)
}

fn blend(under: [u8; 3], over: [u8; 3], alpha: f64) -> Rgb<u8> {
    Rgb([0, 1, 2]
        .map(|c| (f64::from(under[c]) * (1.0 - alpha) + f64::from(over[c]) * alpha).round() as u8))
}

/// The overlay picture of `specimen`, with its face when it was read from an image.
pub fn overlay(
    face: Option<(&RgbImage, &Face)>,
    specimen: &Specimen,
    params: &ModelParams,
) -> RgbImage {
    let panels = if face.is_some() { 2 } else { 1 };
    let mut picture = RgbImage::from_pixel(PANEL_PX * panels, PANEL_PX, WHITE);
    let spec = &params.specimen;
    let radius = spec.diameter_m / 2.0;
    // Both halves show the square around the specimen with a 4 % margin.
    let half_width = 1.04 * radius;
    let to_specimen = |u: u32, v: u32| {
        let scale = 2.0 * half_width / f64::from(PANEL_PX);
        (
            (f64::from(u) + 0.5) * scale - half_width,
            half_width - (f64::from(v) + 0.5) * scale,
        )
    };
    let colour_of = |x: f64, y: f64, own: u32| match face {
        Some((_, face)) => match face.label(pixel_at(face, x, y).0, pixel_at(face, x, y).1) {
            Label::Particle(k) => particle_colour(k),
            _ => particle_colour(own),
        },
        None => particle_colour(own),
    };

    if let Some((image, face)) = face {
        for v in 0..PANEL_PX {
            for u in 0..PANEL_PX {
                let (x, y) = to_specimen(u, v);
                let (px, py) = pixel_at(face, x, y);
                let under = image.get_pixel(px, py).0;
                let label = face.label(px, py);
                let (right, below) = (
                    pixel_at(face, to_specimen(u + 1, v).0, y),
                    pixel_at(face, x, to_specimen(u, v + 1).1),
                );
                let edge = matches!(label, Label::Particle(_))
                    && (face.label(right.0, right.1) != label
                        || face.label(below.0, below.1) != label);
                let shown = match label {
                    _ if edge => WHITE,
                    Label::Particle(k) => blend(under, particle_colour(k), 0.5),
                    Label::Void => blend(under, VOID, 0.8),
                    Label::Mastic => Rgb(under),
                    Label::Outside => blend(under, [255, 255, 255], 0.5),
                };
                picture.put_pixel(u, v, shown);
            }
        }
        let scale = f64::from(PANEL_PX) / (2.0 * half_width);
        let circle_r = (radius * scale).round() as i32;
        let middle = (PANEL_PX / 2) as i32;
        draw_hollow_circle_mut(&mut picture, (middle, middle), circle_r, Rgb([250, 210, 0]));
    }

    let left = (panels - 1) * PANEL_PX;
    let scale = f64::from(PANEL_PX) / (2.0 * half_width);
    let disc_px = ((0.5 * spec.disc_diameter_m * scale).round() as i32).max(1);
    let at = |x: f64, y: f64| {
        (
            left as i32 + ((x + half_width) * scale).round() as i32,
            ((half_width - y) * scale).round() as i32,
        )
    };
    let sites = specimen_lattice(spec);
    for (p, site) in sites.iter().zip(specimen.layout(params)) {
        if !in_outline(params, *p) {
            continue;
        }
        let colour = match site {
            Site::Mastic => MASTIC,
            Site::Void => VOID,
            Site::Aggregate(k) => colour_of(p.x, p.y, k),
        };
        draw_filled_circle_mut(&mut picture, at(p.x, p.y), disc_px, Rgb(colour));
    }
    picture
}
