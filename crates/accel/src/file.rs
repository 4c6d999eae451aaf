//! The calibration and alignment files (JSON, each with `"format"` and `"version"`).

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::align::Alignment;
use crate::calibrate::{Calibration, CalibrationModel};
use crate::detect::StaticDetection;
use crate::error::{AccelError, Result};
use crate::readings::{Normalisation, ReadingUnit};

/// The `"format"` of a calibration file.
pub const CALIBRATION_FORMAT: &str = "laserprof/accel-calibration";
/// The `"format"` of an alignment file.
pub const ALIGNMENT_FORMAT: &str = "laserprof/accel-alignment";
/// The version written and the only one read.
pub const FILE_VERSION: u32 = 1;

/// How raw readings become normalised readings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ReadingSetup {
    /// The raw unit.
    pub unit: ReadingUnit,
    /// Eq. 6.3's limits and the optional ratiometric correction.
    pub normalisation: Normalisation,
}

/// One model's fit, for choosing a model by AIC.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ModelSummary {
    /// The model.
    pub model: CalibrationModel,
    /// Its nominal parameter count.
    pub parameters: usize,
    /// Its Jacobian's rank at the solution.
    pub rank: usize,
    /// Residual RMS, g.
    pub residual_rms_g: f64,
    /// AIC.
    pub aic: f64,
}

impl ModelSummary {
    /// The summary of a fitted calibration.
    pub fn of(cal: &Calibration) -> Self {
        Self {
            model: cal.model,
            parameters: cal.model.parameter_count(),
            rank: cal.rank,
            residual_rms_g: cal.residual_rms_g,
            aic: cal.aic,
        }
    }
}

/// A calibration file: `"format": "laserprof/accel-calibration"`, `"version": 1`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CalibrationFile {
    /// Always [`CALIBRATION_FORMAT`].
    pub format: String,
    /// Always [`FILE_VERSION`].
    pub version: u32,
    /// The version of the tool that wrote it.
    pub tool_version: String,
    /// How the raw readings were normalised before calibration.
    pub reading: ReadingSetup,
    /// The model, parameters, covariance, residuals and poses used.
    #[serde(flatten)]
    pub calibration: Calibration,
    /// The mounting alignment, when one was determined with the calibration.
    pub alignment: Option<Alignment>,
    /// Every model fitted, with its AIC (the lowest is preferred).
    pub comparison: Vec<ModelSummary>,
    /// The static-interval detection, when the poses came from a continuous log.
    pub static_detection: Option<StaticDetection>,
}

/// An alignment file: `"format": "laserprof/accel-alignment"`, `"version": 1`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct AlignmentFile {
    /// Always [`ALIGNMENT_FORMAT`].
    pub format: String,
    /// Always [`FILE_VERSION`].
    pub version: u32,
    /// The version of the tool that wrote it.
    pub tool_version: String,
    /// How the raw readings were normalised.
    pub reading: ReadingSetup,
    /// The calibration file applied to the readings first, if any.
    pub calibration_file: Option<String>,
    /// The alignment.
    #[serde(flatten)]
    pub alignment: Alignment,
}

fn parse_checked<T: for<'de> Deserialize<'de>>(text: &str, path: &Path, format: &str) -> Result<T> {
    let bad = |message: String| AccelError::File {
        path: path.to_path_buf(),
        message,
    };
    let value: serde_json::Value =
        serde_json::from_str(text).map_err(|e| bad(format!("not JSON: {e}")))?;
    let found = value.get("format").and_then(|f| f.as_str()).unwrap_or("");
    if found != format {
        return Err(bad(format!("\"format\" is '{found}', expected '{format}'")));
    }
    let version = value.get("version").and_then(serde_json::Value::as_u64);
    if version != Some(u64::from(FILE_VERSION)) {
        return Err(bad(format!(
            "\"version\" is {version:?}, this build reads version {FILE_VERSION}"
        )));
    }
    serde_json::from_value(value).map_err(|e| bad(format!("malformed {format} file: {e}")))
}

fn read_text(path: &Path) -> Result<String> {
    std::fs::read_to_string(path).map_err(|source| AccelError::Io {
        path: path.to_path_buf(),
        source,
    })
}

impl CalibrationFile {
    /// A new file record.
    pub fn new(tool_version: &str, reading: ReadingSetup, calibration: Calibration) -> Self {
        Self {
            format: CALIBRATION_FORMAT.into(),
            version: FILE_VERSION,
            tool_version: tool_version.into(),
            reading,
            calibration,
            alignment: None,
            comparison: Vec::new(),
            static_detection: None,
        }
    }

    /// The file as pretty JSON.
    ///
    /// # Errors
    /// [`AccelError::InvalidParameter`] if serialisation fails (a non-finite number).
    pub fn to_json(&self) -> Result<String> {
        serde_json::to_string_pretty(self)
            .map_err(|e| AccelError::InvalidParameter(format!("cannot write the calibration: {e}")))
    }

    /// Reads and checks a calibration file.
    ///
    /// # Errors
    /// [`AccelError::Io`], or [`AccelError::File`] for a wrong format, version or content.
    pub fn load(path: &Path) -> Result<Self> {
        let file: Self = parse_checked(&read_text(path)?, path, CALIBRATION_FORMAT)?;
        file.calibration.validate().map_err(|e| AccelError::File {
            path: path.to_path_buf(),
            message: e.to_string(),
        })?;
        if let Some(a) = &file.alignment {
            a.validate().map_err(|e| AccelError::File {
                path: path.to_path_buf(),
                message: e.to_string(),
            })?;
        }
        Ok(file)
    }
}

impl AlignmentFile {
    /// A new file record.
    pub fn new(
        tool_version: &str,
        reading: ReadingSetup,
        calibration_file: Option<String>,
        alignment: Alignment,
    ) -> Self {
        Self {
            format: ALIGNMENT_FORMAT.into(),
            version: FILE_VERSION,
            tool_version: tool_version.into(),
            reading,
            calibration_file,
            alignment,
        }
    }

    /// The file as pretty JSON.
    ///
    /// # Errors
    /// [`AccelError::InvalidParameter`] if serialisation fails.
    pub fn to_json(&self) -> Result<String> {
        serde_json::to_string_pretty(self)
            .map_err(|e| AccelError::InvalidParameter(format!("cannot write the alignment: {e}")))
    }

    /// Reads and checks an alignment file.
    ///
    /// # Errors
    /// [`AccelError::Io`], or [`AccelError::File`] for a wrong format, version or content.
    pub fn load(path: &Path) -> Result<Self> {
        let file: Self = parse_checked(&read_text(path)?, path, ALIGNMENT_FORMAT)?;
        file.alignment.validate().map_err(|e| AccelError::File {
            path: path.to_path_buf(),
            message: e.to_string(),
        })?;
        Ok(file)
    }
}
