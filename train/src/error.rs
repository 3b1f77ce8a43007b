//! What can go wrong training, evaluating, scoring confidence, running the ablation or the
//! suite: each error names the file, the config key or the stage, and what was expected.

use cotnav_data::DataError;
use cotnav_labels::LabelError;
use cotnav_model::ModelError;
use std::path::{Path, PathBuf};

/// Another library's error, kept as the cause of a [`TrainError`].
pub type Cause = Box<dyn std::error::Error + Send + Sync>;

/// An error of cotnav-train.
#[derive(Debug, thiserror::Error)]
pub enum TrainError {
    /// A dataset file could not be read or written, or is not what dataset v1 expects.
    #[error(transparent)]
    Data(#[from] DataError),
    /// Writing a label set failed.
    #[error(transparent)]
    Labels(#[from] LabelError),
    /// A network could not be built or its weights read.
    #[error(transparent)]
    Model(#[from] ModelError),
    /// A config file, a `--set` override or a key's value is not what cotnav expects; the
    /// message starts with the file or the key.
    #[error("{0}")]
    Config(String),
    /// A file of a run (config, checkpoint, metrics, report, TensorBoard log) or of a label set
    /// could not be read, parsed or written.
    #[error("{}: {what}", path.display())]
    File {
        /// The file.
        path: PathBuf,
        /// What was being done, or what was expected of it.
        what: String,
        /// The cause.
        #[source]
        source: Cause,
    },
    /// The synthetic world a run or the suite asked for could not be made.
    #[error("{what}: the synthetic world cannot be made")]
    World {
        /// The world: its config keys, or its name in the suite.
        what: String,
        /// The generator's error.
        #[source]
        source: cotnav_data::worlds::WorldError,
    },
    /// A checkpoint is missing or does not fit the network.
    #[error("{0}")]
    Checkpoint(String),
    /// What a run needs is not there: keyframes, labels, masks, a synthetic world.
    #[error("{0}")]
    Input(String),
    /// A figure cannot be computed from what the run saw (e.g. σ of the mask errors).
    #[error("{0}")]
    Undefined(String),
    /// A reference program (the PyTorch twin) failed or printed what was not expected.
    #[error("{0}")]
    Reference(String),
    /// The data loader's threads stopped before the last batch.
    #[error("the data loader stopped: no batch left")]
    LoaderStopped,
    /// A tensor could not be read back from the backend.
    #[error("tensor data: {0}")]
    Tensor(String),
}

impl TrainError {
    /// A [`TrainError::File`] error on `path` while doing `what`.
    pub fn file(path: impl AsRef<Path>, what: impl Into<String>, source: impl Into<Cause>) -> Self {
        TrainError::File {
            path: path.as_ref().to_path_buf(),
            what: what.into(),
            source: source.into(),
        }
    }
}

impl From<burn::tensor::DataError> for TrainError {
    fn from(e: burn::tensor::DataError) -> Self {
        TrainError::Tensor(format!("{e:?}"))
    }
}

/// Attaches a file and what was being done to another library's error.
pub(crate) trait OnFile<T> {
    /// Maps the error to [`TrainError::File`] on `path`.
    fn on_file(self, path: &Path, what: &str) -> Result<T>;
}

impl<T, E: Into<Cause>> OnFile<T> for std::result::Result<T, E> {
    fn on_file(self, path: &Path, what: &str) -> Result<T> {
        self.map_err(|e| TrainError::file(path, what, e))
    }
}

/// Result of cotnav-train.
pub type Result<T> = std::result::Result<T, TrainError>;
