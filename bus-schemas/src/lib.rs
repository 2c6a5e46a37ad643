//! Message types, service names and the one `open_*` function per iceoryx2 service (issue 4).
