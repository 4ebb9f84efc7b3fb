"""Deployment data: the building map, the task catalog, example pools,
deployment files and Zenoh configurations.  Installed as ``opportune.deploy``
so the built-in map and catalog are found wherever Opportune is installed."""
