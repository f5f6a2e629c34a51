//! Checkpoints: the whole learning state of a run, so that a stopped run
//! continues exactly where it was and ends byte-identical to one never stopped.
//!
//! A checkpoint file is one header line, `glance-checkpoint VERSION CRC32 LENGTH`,
//! then LENGTH bytes of JSON. The length catches a file cut short, the CRC-32 a
//! corrupted one, the version a file from another glance.

use std::path::Path;

use glance_learn::{AgentState, QTable};
use serde::{Deserialize, Serialize};

use crate::config::Config;
use crate::io::write_atomic;
use crate::metrics::EpisodeMetrics;
use crate::perception::PerceptionState;
use crate::setup::Rng;

/// The file a run folder keeps its checkpoint in.
pub const CHECKPOINT_FILE: &str = "checkpoint.json";
/// The first word of every checkpoint.
pub const MAGIC: &str = "glance-checkpoint";
/// The checkpoint version this build reads and writes.
pub const VERSION: u64 = 1;
/// The largest checkpoint read, in bytes.
pub const MAX_BYTES: usize = 1 << 30;

/// The learning state after `episode` episodes.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Checkpoint {
    /// The run's resolved configuration.
    pub config: Config,
    /// Episodes completed.
    pub episode: usize,
    /// The learner's tables (values and visits), traces and pending action.
    pub agent: AgentState,
    /// The world's random generator (starts, light phases and flips).
    pub world_rng: Rng,
    /// The agent's random generator (exploration, ties).
    pub agent_rng: Rng,
    /// The metrics of every completed episode.
    pub metrics: Vec<EpisodeMetrics>,
    /// What the perception pipeline carries from step to step (the visual
    /// pipeline's frame generator); nothing for symbolic runs.
    #[serde(default)]
    pub perception: PerceptionState,
}

/// A checkpoint that cannot be used, and why.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("{0}")]
pub struct CheckpointError(pub String);

impl Checkpoint {
    /// The stored table the greedy policy reads (the last of the agent's tables).
    pub fn table(&self) -> Option<QTable> {
        let (values, visits) = self.agent.tables.last()?;
        QTable::from_parts(
            self.agent.n_states,
            self.agent.n_actions,
            values.clone(),
            visits.clone(),
        )
    }

    /// The file's bytes: header line, then the JSON payload.
    pub fn encode(&self) -> Vec<u8> {
        let payload = serde_json::to_vec(self).unwrap_or_default();
        let mut out = format!(
            "{MAGIC} {VERSION} {:08x} {}\n",
            crc32fast::hash(&payload),
            payload.len()
        )
        .into_bytes();
        out.extend_from_slice(&payload);
        out
    }

    /// Read a checkpoint's bytes; `name` names the file in every error.
    pub fn decode(name: &str, bytes: &[u8]) -> Result<Checkpoint, CheckpointError> {
        let bad = |what: String| CheckpointError(format!("{name}: {what}"));
        let Some(newline) = bytes.iter().position(|b| *b == b'\n') else {
            return Err(bad("not a glance checkpoint (no header line)".into()));
        };
        let header = std::str::from_utf8(&bytes[..newline])
            .map_err(|_| bad("not a glance checkpoint".into()))?;
        let fields: Vec<&str> = header.split(' ').collect();
        if fields.first() != Some(&MAGIC) || fields.len() != 4 {
            return Err(bad("not a glance checkpoint (its header is not `glance-checkpoint VERSION CRC LENGTH`)".into()));
        }
        let version: u64 = fields[1]
            .parse()
            .map_err(|_| bad(format!("unreadable version {:?}", fields[1])))?;
        if version != VERSION {
            let when = if version > VERSION {
                "a newer"
            } else {
                "an older"
            };
            return Err(bad(format!(
                "checkpoint version {version} comes from {when} glance; this one reads version {VERSION}"
            )));
        }
        let crc = u32::from_str_radix(fields[2], 16)
            .map_err(|_| bad(format!("unreadable checksum {:?}", fields[2])))?;
        let len: usize = fields[3]
            .parse()
            .map_err(|_| bad(format!("unreadable length {:?}", fields[3])))?;
        let payload = &bytes[newline + 1..];
        if payload.len() < len {
            return Err(bad(format!(
                "the checkpoint is cut short: {} of {len} bytes; it cannot be resumed",
                payload.len()
            )));
        }
        if payload.len() > len {
            return Err(bad(format!(
                "{} bytes follow the checkpoint's end",
                payload.len() - len
            )));
        }
        if crc32fast::hash(payload) != crc {
            return Err(bad(
                "the checkpoint is corrupt (its checksum does not match); it cannot be resumed"
                    .into(),
            ));
        }
        let ckpt: Checkpoint = serde_json::from_slice(payload)
            .map_err(|e| bad(format!("the checkpoint's contents are unreadable: {e}")))?;
        ckpt.config
            .validate()
            .map_err(|e| bad(format!("its configuration is invalid: {e}")))?;
        if ckpt.table().is_none() {
            return Err(bad("its Q-table does not match its shape".into()));
        }
        if ckpt.metrics.len() != ckpt.episode || ckpt.episode > ckpt.config.episodes {
            return Err(bad(format!(
                "it says {} episodes are done but holds {} episodes of metrics (of {})",
                ckpt.episode,
                ckpt.metrics.len(),
                ckpt.config.episodes
            )));
        }
        Ok(ckpt)
    }

    /// Read `dir/checkpoint.json`, if there is one.
    pub fn read(dir: &Path) -> Result<Option<Checkpoint>, CheckpointError> {
        let path = dir.join(CHECKPOINT_FILE);
        let name = path.display().to_string();
        match std::fs::metadata(&path) {
            Err(_) => return Ok(None),
            Ok(m) if m.len() as usize > MAX_BYTES => {
                return Err(CheckpointError(format!(
                    "{name}: larger than {MAX_BYTES} bytes"
                )));
            }
            Ok(_) => {}
        }
        let bytes = std::fs::read(&path)
            .map_err(|e| CheckpointError(format!("{name}: cannot read: {e}")))?;
        Checkpoint::decode(&name, &bytes).map(Some)
    }

    /// Write `dir/checkpoint.json` atomically: a temporary file, flushed to
    /// disk, then renamed over the old one.
    pub fn write(&self, dir: &Path) -> std::io::Result<()> {
        write_atomic(&dir.join(CHECKPOINT_FILE), &self.encode())
    }
}
