//! A run's shared memory: the files iceoryx2 makes for it, in `/dev/shm`
//! and in iceoryx2's own directory, kept to their owner, and removed once
//! the run is over, or when its launcher died and left them behind.

use iceoryx2::prelude::*;

use crate::services::Bus;

/// The file-name prefix of a run's shared memory: the run's prefix and a dot,
/// which no prefix contains, so run `p`'s files never look like run `p1`'s.
pub(crate) fn file_prefix(prefix: &str) -> String {
    format!("{prefix}.")
}

/// The endings of the files iceoryx2 makes for a run, from its
/// configuration (the default one, which every process of a run uses), and
/// the few its configuration does not name: its event services' management
/// segment, and the context and owner lock of a node's monitor token. Read
/// once: cleanup asks for them for every file it looks at.
fn file_suffixes() -> &'static [String] {
    static SUFFIXES: std::sync::OnceLock<Vec<String>> = std::sync::OnceLock::new();
    SUFFIXES.get_or_init(read_file_suffixes)
}

/// [`file_suffixes`], from the configuration.
fn read_file_suffixes() -> Vec<String> {
    let config = Config::default();
    let (service, node) = (&config.global.service, &config.global.node);
    let monitor = node.monitor_suffix.to_string();
    let mut suffixes: Vec<String> = [
        &service.data_segment_suffix,
        &service.static_config_storage_suffix,
        &service.dynamic_config_storage_suffix,
        &service.connection_suffix,
        &service.event_connection_suffix,
        &service.blackboard_mgmt_suffix,
        &service.blackboard_data_suffix,
        &service.type_definition_suffix,
        &node.monitor_suffix,
        &node.static_config_suffix,
        &node.service_tag_suffix,
        &node.port_tag_suffix,
        &node.global_mgmt_suffix,
    ]
    .iter()
    .map(|s| s.to_string())
    .collect();
    suffixes.extend([
        ".event_mgmt".to_string(),
        format!("{monitor}_context"),
        format!("{monitor}_owner_lock"),
    ]);
    suffixes
}

/// iceoryx2's own directory (its default configuration): services, nodes,
/// and its root (event sockets).
pub(crate) fn iceoryx2_dirs() -> [std::path::PathBuf; 3] {
    let config = Config::default();
    let path = |p: iceoryx2::prelude::Path| std::path::PathBuf::from(p.to_string());
    [
        path(config.global.service_dir()),
        path(config.global.node_dir()),
        path(*config.global.root_path()),
    ]
}

/// Whether `name`, in iceoryx2's directory, is a file it keeps for the run
/// with `prefix`: the run's file prefix and one of iceoryx2's endings.
fn is_run_record(name: &str, prefix: &str) -> bool {
    name.starts_with(&file_prefix(prefix)) && file_suffixes().iter().any(|s| name.ends_with(s.as_str()))
}

/// Whether the entry is a file (or a socket) of this user's, not a folder.
pub(crate) fn owned_file(entry: &std::fs::DirEntry) -> bool {
    use std::os::unix::fs::MetadataExt;
    let me = std::fs::metadata("/proc/self").map(|m| m.uid());
    entry
        .metadata()
        .is_ok_and(|m| !m.is_dir() && me.is_ok_and(|me| m.uid() == me))
}

/// This user's files of the run with `prefix`: its shared memory in
/// `/dev/shm`, and what iceoryx2 keeps of its services and nodes in its own
/// directory (node folders included, one level down).
pub fn run_files(prefix: &str) -> Vec<std::path::PathBuf> {
    let entries = |dir: &std::path::Path| std::fs::read_dir(dir).into_iter().flatten().flatten();
    let mut files: Vec<std::path::PathBuf> = entries(std::path::Path::new("/dev/shm"))
        .filter(|e| owned_file(e) && is_run_file(&e.file_name().to_string_lossy(), prefix))
        .map(|e| e.path())
        .collect();
    let [services, nodes, root] = iceoryx2_dirs();
    for dir in [services, nodes.clone(), root] {
        for e in entries(&dir) {
            let inner: Vec<std::fs::DirEntry> = match e.file_type() {
                // A node's folder: one level down, in the nodes folder only.
                Ok(t) if t.is_dir() && dir == nodes => entries(&e.path()).collect(),
                _ => vec![e],
            };
            files.extend(
                inner
                    .iter()
                    .filter(|e| owned_file(e) && is_run_record(&e.file_name().to_string_lossy(), prefix))
                    .map(std::fs::DirEntry::path),
            );
        }
    }
    files
}

/// Makes the run's shared memory this user's alone: iceoryx2 opens one
/// management file to everyone (`.global_mgmt`); the rest it makes owner-only.
pub(crate) fn keep_to_owner(prefix: &str) {
    use std::os::unix::fs::PermissionsExt;
    for file in run_files(prefix) {
        if let Ok(m) = std::fs::metadata(&file)
            && m.permissions().mode() & 0o077 != 0
        {
            let _ = std::fs::set_permissions(&file, std::fs::Permissions::from_mode(m.permissions().mode() & 0o700));
        }
    }
}

/// Whether `name`, in `/dev/shm`, is one of the files iceoryx2 makes for the
/// run with `prefix`: the run's file prefix, a hexadecimal hash, then
/// iceoryx2's own parts and endings.
pub(crate) fn is_run_file(name: &str, prefix: &str) -> bool {
    let Some(rest) = name.strip_prefix(&file_prefix(prefix)) else {
        return false;
    };
    let hash = rest.bytes().take_while(u8::is_ascii_hexdigit).count();
    hash >= 16 && file_suffixes().iter().any(|s| rest.ends_with(s.as_str()))
}

impl Bus {
    /// Removes the shared memory in `/dev/shm` of a finished run's bus: the
    /// files iceoryx2 made for that prefix, owned by this user, and no
    /// other. Call it once the run's own processes are gone (iceoryx2 removes
    /// what live processes keep in its directory as they leave). Returns how
    /// many files went.
    pub fn remove_leftovers(prefix: &str) -> usize {
        let shm = std::path::Path::new("/dev/shm");
        run_files(prefix)
            .into_iter()
            .filter(|f| f.starts_with(shm))
            .map(|f| usize::from(std::fs::remove_file(f).is_ok()))
            .sum()
    }

    /// Removes everything of a run none of whose processes lives (its
    /// launcher was SIGKILLed): its shared memory and what iceoryx2 keeps
    /// of its services and nodes in its own directory, with the node
    /// folders that leaves empty. Returns how many files went.
    pub fn remove_dead_run(prefix: &str) -> usize {
        let mut removed = 0;
        for file in run_files(prefix) {
            removed += usize::from(std::fs::remove_file(&file).is_ok());
            // A node's folder, once that left it empty (and no other folder).
            let nodes = &iceoryx2_dirs()[1];
            if let Some(dir) = file.parent().filter(|d| d.parent() == Some(nodes.as_path())) {
                let _ = std::fs::remove_dir(dir);
            }
        }
        removed
    }

    /// Removes what runs with launcher-made prefixes (`lsmdp_PID_…`) whose
    /// launcher has died left behind (a SIGKILLed `lsmdp run`), in
    /// `/dev/shm` and in iceoryx2's directory. Returns how many files went.
    pub fn reclaim_dead_runs() -> usize {
        let entries = |dir: &std::path::Path| std::fs::read_dir(dir).into_iter().flatten().flatten();
        let mut names: Vec<String> = entries(std::path::Path::new("/dev/shm"))
            .chain(entries(&iceoryx2_dirs()[0]))
            .map(|e| e.file_name().to_string_lossy().into_owned())
            .collect();
        names.retain(|name| {
            let prefix = name.split('.').next().unwrap_or_default();
            let pid = prefix.strip_prefix("lsmdp_").and_then(|rest| rest.split('_').next());
            match pid.and_then(|p| p.parse::<u32>().ok()) {
                Some(pid) => {
                    !std::path::Path::new(&format!("/proc/{pid}")).exists()
                        && (is_run_file(name, prefix) || is_run_record(name, prefix))
                }
                None => false,
            }
        });
        let mut dead: Vec<&str> = names.iter().filter_map(|n| n.split('.').next()).collect();
        dead.sort();
        dead.dedup();
        dead.iter().map(|p| Bus::remove_dead_run(p)).sum()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_dead_launchers_files_go_from_both_directories_and_nothing_else_does() {
        let dead = format!("lsmdp_{}_t", 4_000_000_000 + std::process::id() % 100_000);
        let live = format!("lsmdp_{}_t", std::process::id());
        let [services, nodes, _] = iceoryx2_dirs();
        let node_dir = nodes.join(format!("{dead}-node"));
        std::fs::create_dir_all(&services).unwrap();
        std::fs::create_dir_all(&node_dir).unwrap();
        let hash = "0123456789abcdef0123";
        let theirs = [
            std::path::PathBuf::from(format!("/dev/shm/{dead}.{hash}.service")),
            services.join(format!("{dead}.{hash}.service")),
            nodes.join(format!("{dead}.{hash}.node_monitor_owner_lock")),
            node_dir.join(format!("{dead}.node.details")),
        ];
        let kept = [
            std::path::PathBuf::from(format!("/dev/shm/{live}.{hash}.service")),
            std::path::PathBuf::from(format!("/dev/shm/{dead}_notours")),
            services.join(format!("x{dead}.{hash}.service")),
        ];
        for f in theirs.iter().chain(&kept) {
            std::fs::write(f, b"x").unwrap();
        }
        assert!(Bus::reclaim_dead_runs() >= theirs.len());
        for f in &theirs {
            assert!(!f.exists(), "{} is still there", f.display());
        }
        assert!(!node_dir.exists(), "the emptied node folder is still there");
        for f in &kept {
            assert!(f.exists(), "{} was removed", f.display());
            std::fs::remove_file(f).unwrap();
        }
    }
}
