//! Reading a ROS1 bag with the rosbag crate, guarded: the crate slices the file at the header's
//! `index_pos` and panics on a bag whose recording was interrupted (index_pos = 0, or beyond the
//! end of a truncated file), so the header is checked here first.

use cotnav_data::error::{DataError, Result};
use rosbag::{ChunkRecord, IndexRecord, MessageRecord, RosBag};
use std::collections::BTreeMap;
use std::path::Path;

const VERSION: &[u8] = b"#ROSBAG V2.0\n";

/// The `index_pos` field of the bag header record.
fn index_pos(path: &Path, data: &[u8]) -> Result<u64> {
    let bad = |what: &str| DataError::format(path, "bag header", what.to_string());
    if !data.starts_with(VERSION) {
        return Err(bad(
            "a ROS1 bag (`#ROSBAG V2.0`); ROS2 bags and bag v1.2 are not read",
        ));
    }
    let mut at = VERSION.len();
    let u32_at = |at: usize| -> Option<usize> {
        data.get(at..at + 4)
            .map(|b| u32::from_le_bytes([b[0], b[1], b[2], b[3]]) as usize)
    };
    let header_len = u32_at(at).ok_or_else(|| bad("a header record; the file ends first"))?;
    at += 4;
    let end = at + header_len;
    if end > data.len() {
        return Err(bad("a header record; the file ends first"));
    }
    while at + 4 <= end {
        let field_len = u32_at(at).ok_or_else(|| bad("header fields"))?;
        let field = data
            .get(at + 4..at + 4 + field_len)
            .ok_or_else(|| bad("header fields within the header"))?;
        if let Some(value) = field.strip_prefix(b"index_pos=") {
            let bytes: [u8; 8] = value.try_into().map_err(|_| bad("an 8-byte index_pos"))?;
            return Ok(u64::from_le_bytes(bytes));
        }
        at += 4 + field_len;
    }
    Err(bad("an index_pos field"))
}

/// What [`Bag::for_each`] calls per message: (topic, message type, record time in seconds,
/// serialised bytes). The record time is when the recorder received the message: the stamp of
/// a message without a header.
pub type Visitor<'a> = dyn FnMut(&str, &str, f64, &[u8]) -> Result<()> + 'a;

/// One connection (a topic) of a bag.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Topic {
    /// Message type, e.g. `sensor_msgs/Image`.
    pub msgtype: String,
    /// Messages on it.
    pub messages: u64,
}

/// An opened, indexed bag.
pub struct Bag {
    bag: RosBag,
    path: std::path::PathBuf,
    /// File size in bytes.
    pub bytes: u64,
}

impl Bag {
    /// Opens `path`, refusing a bag without an index (an interrupted recording) or truncated.
    pub fn open(path: &Path) -> Result<Self> {
        use std::io::Read;
        let file = std::fs::File::open(path).map_err(|e| DataError::io(path, e))?;
        let bytes = file.metadata().map_err(|e| DataError::io(path, e))?.len();
        let mut head = Vec::new();
        file.take(1 << 16)
            .read_to_end(&mut head)
            .map_err(|e| DataError::io(path, e))?;
        let index = index_pos(path, &head)?;
        if index == 0 {
            return Err(DataError::format(
                path,
                "bag header",
                "an index (index_pos is 0: the recording was interrupted before the bag was closed; run `rosbag reindex` on it)".to_string(),
            ));
        }
        if index > bytes {
            return Err(DataError::format(
                path,
                "bag header",
                format!(
                    "the index at byte {index}, but the file has {bytes} bytes: it is truncated"
                ),
            ));
        }
        let bag = RosBag::new(path).map_err(|e| DataError::io(path, e))?;
        Ok(Bag {
            bag,
            path: path.to_path_buf(),
            bytes,
        })
    }

    /// The message definition of every type in the bag (its connection records' text), by
    /// type.
    pub fn definitions(&self) -> Result<BTreeMap<String, String>> {
        let mut found = BTreeMap::new();
        for record in self.bag.index_records() {
            let record = record.map_err(|e| {
                DataError::format(
                    &self.path,
                    "index section",
                    format!("readable records ({e}); the bag is damaged"),
                )
            })?;
            if let IndexRecord::Connection(c) = record {
                found.insert(c.tp.to_string(), c.message_definition.to_string());
            }
        }
        Ok(found)
    }

    /// Every message in file order: `visit(topic, msgtype, time, data)`.
    pub fn for_each(&self, visit: &mut Visitor) -> Result<()> {
        let mut connections: BTreeMap<u32, (String, String)> = BTreeMap::new();
        let corrupt = |e: rosbag::Error| {
            DataError::format(
                &self.path,
                "chunk section",
                format!("readable records ({e}); the bag is damaged"),
            )
        };
        for record in self.bag.chunk_records() {
            let ChunkRecord::Chunk(chunk) = record.map_err(corrupt)? else {
                continue;
            };
            for message in chunk.messages() {
                match message.map_err(corrupt)? {
                    MessageRecord::Connection(c) => {
                        connections.insert(c.id, (c.topic.to_string(), c.tp.to_string()));
                    }
                    MessageRecord::MessageData(m) => {
                        let (topic, msgtype) = connections.get(&m.conn_id).ok_or_else(|| {
                            DataError::format(
                                &self.path,
                                "chunk section",
                                format!(
                                    "a connection record before messages of connection {}",
                                    m.conn_id
                                ),
                            )
                        })?;
                        visit(topic, msgtype, m.time as f64 * 1e-9, m.data)?;
                    }
                }
            }
        }
        Ok(())
    }
}
