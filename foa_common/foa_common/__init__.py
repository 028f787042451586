"""foa_common: node plumbing shared by the FOA stack's nodes (parameters, QoS, lockstep clock)."""
