//! Multi-process end-to-end tests: real world, robot and solver processes on a private iceoryx2 prefix (issue 4).
