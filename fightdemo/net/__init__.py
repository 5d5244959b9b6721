"""Online play: the determinism probe, the wire protocol, rollback and the UDP link."""
