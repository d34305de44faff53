//! Quality of a material against its photos (docs/QUALITY.md, "Materials"): each map's report
//! as [`compare`] gives it, and the error of the correlations between all the maps' channels.

use super::Comparison;
use super::compare;
use crate::error::{Error, Result};
use crate::example::MapExample;
use crate::model::MapInfo;

/// The report of [`compare_maps`].
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct MapsComparison {
    /// Per map, its name and [`compare`] of the rendered map against its photo (a grey map as
    /// R = G = B).
    pub maps: Vec<(String, Comparison)>,
    /// Pearson correlations between every channel of every map, in the photos (output order).
    pub correlation_photo: Vec<Vec<f64>>,
    /// The same in the render.
    pub correlation_candidate: Vec<Vec<f64>>,
    /// Largest `|r_candidate − r_photo|` over the pairs of channels of different maps.
    pub correlation_error: f64,
}

/// Pearson correlations between the columns of `values` (one vector per channel, equal lengths).
/// A constant channel correlates 0 with the others and 1 with itself.
#[must_use]
pub fn correlation_matrix(values: &[Vec<f64>]) -> Vec<Vec<f64>> {
    let n = values.len();
    let stats: Vec<(f64, f64)> = values
        .iter()
        .map(|v| {
            let len = v.len().max(1) as f64;
            let mean = v.iter().sum::<f64>() / len;
            let var = v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / len;
            (mean, var.sqrt())
        })
        .collect();
    (0..n)
        .map(|a| {
            (0..n)
                .map(|b| {
                    if a == b {
                        return 1.0;
                    }
                    let ((ma, sa), (mb, sb)) = (stats[a], stats[b]);
                    if sa == 0.0 || sb == 0.0 {
                        return 0.0;
                    }
                    let len = values[a].len().max(1) as f64;
                    let cov = values[a]
                        .iter()
                        .zip(&values[b])
                        .map(|(x, y)| (x - ma) * (y - mb))
                        .sum::<f64>()
                        / len;
                    cov / (sa * sb)
                })
                .collect()
        })
        .collect()
}

/// Compares a render of a material whose maps are `maps` (`candidate`: the maps' channels together
/// per pixel, in the order of `maps`, as [`crate::Material::render`] writes them, of
/// `candidate_size`) with the photos it was analysed from: [`compare`] per map, and the
/// correlations between channels of different maps.
///
/// # Errors
/// [`Error::InvalidMap`] if the photos are not the material's maps (names and channel counts, in
/// order); [`Error::ExampleSize`] as [`compare`].
pub fn compare_maps(
    photos: &[MapExample],
    maps: &[MapInfo],
    candidate: &[f32],
    candidate_size: [u32; 2],
) -> Result<MapsComparison> {
    let n: usize = maps.iter().map(|m| m.channels as usize).sum();
    if photos.len() != maps.len() {
        return Err(Error::InvalidMap {
            name: String::new(),
            problem: format!(
                "list has {} photos for a material of {} maps",
                photos.len(),
                maps.len()
            ),
        });
    }
    let pixels = candidate.len() / n.max(1);
    let mut photo_channels = Vec::with_capacity(n);
    let mut candidate_channels = Vec::with_capacity(n);
    let mut owner = Vec::with_capacity(n);
    let mut reports = Vec::with_capacity(maps.len());
    let mut start = 0;
    for (m, (photo, info)) in photos.iter().zip(maps).enumerate() {
        let k = info.channels as usize;
        let outputs = start..start + k;
        start += k;
        let grey = k == 1;
        let rgb_of = |px: usize| -> [f32; 3] {
            let v = &candidate[px * n + outputs.start..px * n + outputs.end];
            if grey { [v[0]; 3] } else { [v[0], v[1], v[2]] }
        };
        let rendered: Vec<[f32; 3]> = (0..pixels).map(rgb_of).collect();
        let ex = &photo.example;
        let shot: Vec<[f32; 3]> = if grey {
            ex.pixels().iter().map(|p| [p[0]; 3]).collect()
        } else {
            ex.pixels().to_vec()
        };
        if photo.name != info.name && maps.len() > 1 {
            return Err(Error::InvalidMap {
                name: photo.name.clone(),
                problem: format!("is not the material's map {m} (`{}`)", info.name),
            });
        }
        reports.push((
            info.name.clone(),
            compare(&shot, [ex.width(), ex.height()], &rendered, candidate_size)?,
        ));
        for j in 0..k {
            photo_channels.push(shot.iter().map(|p| f64::from(p[j])).collect::<Vec<_>>());
            candidate_channels.push(rendered.iter().map(|p| f64::from(p[j])).collect::<Vec<_>>());
            owner.push(m);
        }
    }
    let correlation_photo = correlation_matrix(&photo_channels);
    let correlation_candidate = correlation_matrix(&candidate_channels);
    let correlation_error = cross_map_error(&correlation_photo, &correlation_candidate, &owner);
    Ok(MapsComparison {
        maps: reports,
        correlation_photo,
        correlation_candidate,
        correlation_error,
    })
}

/// Largest `|r_candidate − r_photo|` over the pairs of channels of different maps (`owner`: each
/// channel's map).
fn cross_map_error(photo: &[Vec<f64>], candidate: &[Vec<f64>], owner: &[usize]) -> f64 {
    let mut error = 0.0f64;
    for a in 0..owner.len() {
        for b in 0..owner.len() {
            if owner[a] != owner[b] {
                error = error.max((candidate[a][b] - photo[a][b]).abs());
            }
        }
    }
    error
}
