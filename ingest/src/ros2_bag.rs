//! Reading a ROS2 bag (rosbag2): a folder of `metadata.yaml` and its storage files, SQLite 3
//! (`.db3`, through rusqlite) or MCAP (`.mcap`, through the mcap crate), or one storage file
//! alone. Messages are CDR-serialised ([`crate::ros_msgs::Wire::Cdr`]); their types are named as
//! ROS1 names them (`sensor_msgs/msg/Image` is `sensor_msgs/Image`), so one ingest reads both.

use crate::bag::Visitor;
use cotnav_data::error::{DataError, Result};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// The storage of a rosbag2.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Storage {
    /// SQLite 3 databases (`.db3`), rosbag2's default up to ROS 2 Humble.
    Sqlite,
    /// MCAP files (`.mcap`), the default from ROS 2 Iron on.
    Mcap,
}

/// An opened rosbag2: its storage files in order.
pub struct Ros2Bag {
    files: Vec<PathBuf>,
    storage: Storage,
    /// Bytes of the storage files.
    pub bytes: u64,
}

/// `sensor_msgs/msg/Image` as ROS1 names it, `sensor_msgs/Image`.
fn ros1_name(msgtype: &str) -> String {
    msgtype.replacen("/msg/", "/", 1)
}

/// The storage a file's extension names: `.db3` SQLite, `.mcap` MCAP.
fn storage_of(file: &Path) -> Option<Storage> {
    match file.extension().and_then(|e| e.to_str()) {
        Some("db3") => Some(Storage::Sqlite),
        Some("mcap") => Some(Storage::Mcap),
        _ => None,
    }
}

/// Whether `path` is a rosbag2: a folder with `metadata.yaml` or storage files, or a `.db3` or
/// `.mcap` file.
pub fn is_ros2(path: &Path) -> bool {
    path.is_dir() || storage_of(path).is_some()
}

impl Ros2Bag {
    /// Opens the rosbag2 at `path` (a folder, or one `.db3` or `.mcap` file).
    pub fn open(path: &Path) -> Result<Self> {
        let mut files = if path.is_dir() {
            let entries = std::fs::read_dir(path).map_err(|e| DataError::io(path, e))?;
            let mut found = Vec::new();
            for entry in entries {
                let file = entry.map_err(|e| DataError::io(path, e))?.path();
                if storage_of(&file).is_some() {
                    found.push(file);
                }
            }
            found
        } else {
            vec![path.to_path_buf()]
        };
        files.sort();
        let kind = |f: &PathBuf| storage_of(f).unwrap_or(Storage::Sqlite);
        let Some(storage) = files.first().map(kind) else {
            return Err(DataError::format(
                path,
                "rosbag2 folder",
                "storage files (.db3 or .mcap) beside metadata.yaml; found none",
            ));
        };
        if files.iter().any(|f| kind(f) != storage) {
            return Err(DataError::format(
                path,
                "rosbag2 folder",
                "storage files of one kind (.db3 or .mcap), not both",
            ));
        }
        let mut bytes = 0;
        for file in &files {
            bytes += std::fs::metadata(file)
                .map_err(|e| DataError::io(file, e))?
                .len();
        }
        Ok(Ros2Bag {
            files,
            storage,
            bytes,
        })
    }

    /// The storage kind.
    pub fn storage(&self) -> Storage {
        self.storage
    }

    /// Every message, file by file in record-time order: `visit(topic, msgtype, time, data)`,
    /// `data` the CDR bytes.
    pub fn for_each(&self, visit: &mut Visitor) -> Result<()> {
        for file in &self.files {
            match self.storage {
                Storage::Sqlite => sqlite_messages(file, visit)?,
                Storage::Mcap => mcap_messages(file, visit)?,
            }
        }
        Ok(())
    }
}

impl Ros2Bag {
    /// The message definition of every type its storage files hold (MCAP schemas, the SQLite
    /// `message_definitions` table of rosbag2 since Iron), by type as ROS1 names it.
    pub fn definitions(&self) -> Result<BTreeMap<String, String>> {
        let mut found = BTreeMap::new();
        for file in &self.files {
            match self.storage {
                Storage::Sqlite => sqlite_definitions(file, &mut found)?,
                Storage::Mcap => mcap_definitions(file, &mut found)?,
            }
        }
        Ok(found)
    }
}

fn sqlite_definitions(file: &Path, found: &mut BTreeMap<String, String>) -> Result<()> {
    use rusqlite::{Connection, OpenFlags};
    let fail = |e| sqlite_error(file, e);
    let db = Connection::open_with_flags(file, OpenFlags::SQLITE_OPEN_READ_ONLY).map_err(fail)?;
    // Bags before rosbag2's version 8 have no such table: no definitions.
    let Ok(mut query) =
        db.prepare("SELECT topic_type, encoded_message_definition FROM message_definitions")
    else {
        return Ok(());
    };
    let mut rows = query.query([]).map_err(fail)?;
    while let Some(row) = rows.next().map_err(fail)? {
        let ty: String = row.get(0).map_err(fail)?;
        found.insert(ros1_name(&ty), row.get(1).map_err(fail)?);
    }
    Ok(())
}

/// The error of an MCAP file whose records cannot be read.
fn mcap_damaged(file: &Path) -> impl Fn(mcap::McapError) -> DataError + '_ {
    move |e| {
        DataError::format(
            file,
            "MCAP records",
            format!("readable records ({e}); the file is damaged or truncated"),
        )
    }
}

fn mcap_definitions(file: &Path, found: &mut BTreeMap<String, String>) -> Result<()> {
    let bytes = std::fs::read(file).map_err(|e| DataError::io(file, e))?;
    let damaged = &mcap_damaged(file);
    let summary = mcap::read::Summary::read(&bytes).map_err(damaged)?;
    let schemas: Vec<_> = match summary {
        Some(summary) => summary.schemas.into_values().collect(),
        None => {
            let mut schemas = Vec::new();
            for message in mcap::MessageStream::new(&bytes).map_err(damaged)? {
                schemas.extend(message.map_err(damaged)?.channel.schema.clone());
            }
            schemas
        }
    };
    for schema in schemas {
        found.insert(
            ros1_name(&schema.name),
            String::from_utf8_lossy(&schema.data).into_owned(),
        );
    }
    Ok(())
}

/// The error of a SQLite file that is no rosbag2 database, or that cannot be read now.
fn sqlite_error(file: &Path, e: rusqlite::Error) -> DataError {
    let why = match e.sqlite_error_code() {
        Some(rusqlite::ErrorCode::DatabaseBusy | rusqlite::ErrorCode::DatabaseLocked) => {
            "a database that is not locked (a recorder may still be writing it)".to_string()
        }
        Some(rusqlite::ErrorCode::NotADatabase) => {
            "a rosbag2 SQLite database; the file is not an SQLite database".to_string()
        }
        Some(rusqlite::ErrorCode::DatabaseCorrupt) => {
            "a whole SQLite database; it is damaged or truncated".to_string()
        }
        _ => format!("a rosbag2 SQLite database with tables `topics` and `messages` ({e})"),
    };
    DataError::format(file, "rosbag2 storage", why)
}

fn sqlite_messages(file: &Path, visit: &mut Visitor) -> Result<()> {
    use rusqlite::{Connection, OpenFlags};
    let fail = |e| sqlite_error(file, e);
    let db = Connection::open_with_flags(
        file,
        OpenFlags::SQLITE_OPEN_READ_ONLY | OpenFlags::SQLITE_OPEN_NO_MUTEX,
    )
    .map_err(fail)?;
    let mut topics: BTreeMap<i64, (String, String)> = BTreeMap::new();
    let mut query = db
        .prepare("SELECT id, name, type, serialization_format FROM topics")
        .map_err(fail)?;
    let mut rows = query.query([]).map_err(fail)?;
    while let Some(row) = rows.next().map_err(fail)? {
        let name: String = row.get(1).map_err(fail)?;
        let format: String = row.get(3).map_err(fail)?;
        if format != "cdr" {
            return Err(DataError::format(
                file,
                format!("topic {name}"),
                format!("CDR serialisation; it is `{format}`"),
            ));
        }
        let msgtype: String = row.get(2).map_err(fail)?;
        topics.insert(row.get(0).map_err(fail)?, (name, ros1_name(&msgtype)));
    }
    let mut query = db
        .prepare("SELECT topic_id, timestamp, data FROM messages ORDER BY timestamp, id")
        .map_err(fail)?;
    let mut rows = query.query([]).map_err(fail)?;
    while let Some(row) = rows.next().map_err(fail)? {
        let id: i64 = row.get(0).map_err(fail)?;
        let (topic, msgtype) = topics.get(&id).ok_or_else(|| {
            DataError::format(
                file,
                "table messages",
                format!("topic ids of table topics; found {id}"),
            )
        })?;
        let time: i64 = row.get(1).map_err(fail)?;
        let data = row.get_ref(2).map_err(fail)?.as_blob().map_err(|e| {
            DataError::format(file, format!("topic {topic}"), format!("blob data ({e})"))
        })?;
        visit(topic, msgtype, time as f64 * 1e-9, data)?;
    }
    Ok(())
}

fn mcap_messages(file: &Path, visit: &mut Visitor) -> Result<()> {
    let bytes = std::fs::read(file).map_err(|e| DataError::io(file, e))?;
    let damaged = &mcap_damaged(file);
    for message in mcap::MessageStream::new(&bytes).map_err(damaged)? {
        let message = message.map_err(damaged)?;
        let channel = &message.channel;
        if channel.message_encoding != "cdr" {
            return Err(DataError::format(
                file,
                format!("topic {}", channel.topic),
                format!("CDR messages; they are `{}`", channel.message_encoding),
            ));
        }
        let msgtype = channel
            .schema
            .as_ref()
            .map_or_else(String::new, |s| ros1_name(&s.name));
        visit(
            &channel.topic,
            &msgtype,
            message.log_time as f64 * 1e-9,
            &message.data,
        )?;
    }
    Ok(())
}
