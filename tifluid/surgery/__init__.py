"""Topology changes: merge and split (merge_split), remeshing and mesh upkeep (upkeep), and the
field transfer and refinement a moving liquid needs (flow_upkeep)."""
