//! The small control messages: a `Hello` as the launcher reads it
//! (`bus_schemas::Role::from_u32`, `bus_schemas::check_schema`) and a
//! `Command`'s kinds as the processes read them. A role is read
//! only from its own number; a schema is refused exactly when it is not this
//! build's, with a message that names both versions.

#![no_main]

use arbitrary::Unstructured;
use bus_schemas::{Command, CommandKind, Role, SCHEMA_VERSION, check_schema};
use libfuzzer_sys::fuzz_target;
use lsmdp_fuzz::{command, hello};

fuzz_target!(|data: &[u8]| {
    let mut u = Unstructured::new(data);
    let (Ok(h), Ok(c)) = (hello(&mut u), command(&mut u)) else {
        return;
    };
    match Role::from_u32(h.role) {
        Some(role) => assert_eq!(role as u32, h.role),
        None => assert!(![1, 2, 3].contains(&h.role)),
    }
    match check_schema(&format!("agent (pid {})", h.pid), h.schema) {
        None => assert_eq!(h.schema, SCHEMA_VERSION),
        Some(refusal) => {
            assert_ne!(h.schema, SCHEMA_VERSION);
            assert!(refusal.contains(&h.schema.to_string()) && refusal.contains(&SCHEMA_VERSION.to_string()));
        }
    }
    // Every code the processes read is the code of what they read it as,
    // and a command made of it carries this schema.
    if let Some(kind) = c.kind() {
        assert_eq!(kind.code(), c.command);
        let made = Command::new(kind, c.token);
        assert_eq!(
            (made.schema, made.command, made.token),
            (SCHEMA_VERSION, c.command, c.token)
        );
    }
    assert!(matches!(
        CommandKind::from_code(CommandKind::Gone(h.robot as usize).code()),
        Some(CommandKind::Gone(0 | 1))
    ));
});
