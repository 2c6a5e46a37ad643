//! The output folder's claim: the protocol a folder's records were made
//! under, written or checked, and the episodes borrowed from another
//! folder (`--episodes`).

use std::collections::BTreeMap;
use std::path::Path;

use super::{ExperimentError, Folder, Progress, Setup};
use crate::protocol::Protocol;
use crate::record::{self, Appender, RecordFile};
use crate::stimuli::EpisodeInfo;

/// Writes this run's protocol into `folder`, or, resuming, checks the one
/// there is this run's: a folder holds one experiment.
pub(super) fn claim(
    setup: &Setup,
    folder: &Folder,
    resume: bool,
    existing: &RecordFile,
    progress: &dyn Progress,
) -> Result<(), ExperimentError> {
    let protocol_text = serde_json::to_string_pretty(&setup.protocol).expect("a protocol serializes");
    match std::fs::read_to_string(folder.protocol()) {
        Ok(old) if resume => {
            let old: Protocol = serde_json::from_str(&old).map_err(|error| ExperimentError::NotAProtocol {
                path: folder.protocol(),
                error,
            })?;
            if old.hash() != setup.protocol.hash() {
                return Err(ExperimentError::OtherProtocol {
                    dir: folder.dir.clone(),
                    theirs: old.hash(),
                    ours: setup.protocol.hash(),
                });
            }
        }
        Ok(_) => {
            return Err(ExperimentError::Occupied {
                dir: folder.dir.clone(),
            });
        }
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
            if !existing.records.is_empty() || folder.index().exists() {
                return Err(ExperimentError::Unclaimed {
                    dir: folder.dir.clone(),
                });
            }
            if resume {
                progress.note(&format!("{}: nothing to resume there; starting", folder.dir.display()));
            }
            std::fs::write(folder.protocol(), protocol_text).map_err(|error| ExperimentError::Write {
                path: folder.protocol(),
                error,
            })?;
        }
        Err(error) => {
            return Err(ExperimentError::ReadProtocol {
                path: folder.protocol(),
                error,
            });
        }
    }
    Ok(())
}

/// Takes into the index the episodes recorded in `from` (`--episodes`)
/// that it does not hold, so their records are made from them.
pub(super) fn borrow_episodes(
    from: &Path,
    episodes: &mut BTreeMap<String, EpisodeInfo>,
    index_out: &mut Appender,
) -> Result<(), ExperimentError> {
    let (theirs, _) = record::read_lines::<EpisodeInfo>(&from.join("index.jsonl"))?;
    if theirs.is_empty() {
        return Err(ExperimentError::NoEpisodes {
            from: from.to_path_buf(),
        });
    }
    for mut info in theirs {
        if !episodes.contains_key(&info.id) {
            info.record = from.join(&info.record).display().to_string();
            index_out.append(std::slice::from_ref(&info))?;
            episodes.insert(info.id.clone(), info);
        }
    }
    Ok(())
}
