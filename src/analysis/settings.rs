//! The numbers a run was made with, read from the `wormsim.settings` metadata every
//! output file carries (the resolved scene as RON, `ResolvedScene::settings_ron`): it
//! holds the values actually used, whatever the scene text said.

use super::AnalysisError;
use serde::Deserialize;
use std::collections::HashMap;
use std::path::Path;

/// The metadata key of the resolved settings.
pub const SETTINGS_KEY: &str = "wormsim.settings";

/// The part of a run's resolved settings the analysis needs.
#[derive(Debug, Clone, Deserialize)]
pub struct RunSettings {
    /// eta.
    pub viscosity: f64,
    /// Box edges, if periodic.
    pub periodic_box: Option<[f64; 3]>,
    /// The worms in output order.
    pub worms: Vec<WormSettings>,
    /// The reference period 1/f (the first worm with a `Wave` gait), if any worm beats.
    pub period: Option<f64>,
}

/// A worm's resolved sizes.
#[derive(Debug, Clone, Deserialize)]
pub struct WormSettings {
    /// Bead radius a.
    pub bead_radius: f64,
    /// L = N dL.
    pub length: f64,
    /// W, present exactly when the worm's gait has a frequency (a `Wave`).
    pub worm_number: Option<f64>,
}

impl RunSettings {
    /// Parse the settings in the metadata of `file`.
    pub fn from_metadata(
        metadata: &HashMap<String, String>,
        file: &Path,
    ) -> Result<Self, AnalysisError> {
        let text = metadata.get(SETTINGS_KEY).ok_or_else(|| {
            AnalysisError::new(file, format!("the metadata has no `{SETTINGS_KEY}`"))
        })?;
        ron::from_str(text)
            .map_err(|e| AnalysisError::new(file, format!("cannot parse `{SETTINGS_KEY}`: {e}")))
    }

    /// The worm whose gait defines the period (the first with a `Wave` gait): its index.
    pub fn reference_worm(&self) -> usize {
        self.worms
            .iter()
            .position(|w| w.worm_number.is_some())
            .unwrap_or(0)
    }
}
