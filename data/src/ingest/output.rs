//! The end of an ingest: the tables, `dataset.toml` and `cloud.ply` written into the staged
//! folder, which is then renamed into place.

use crate::atomic::StagedDir;
use crate::cloud::PointCloud;
use crate::dataset::{files, Dataset};
use crate::error::Result;

/// Writes `dataset`'s tables and `cloud` into the staged folder and commits it.
pub fn commit_dataset(staged: StagedDir, dataset: &Dataset, cloud: &PointCloud) -> Result<()> {
    let root = staged.path().to_path_buf();
    dataset.write_tables(&root)?;
    cloud.write(&root.join(files::CLOUD))?;
    staged.commit()?;
    Ok(())
}
