"""The Zenoh transport every process stands on: session configuration and topologies (``session``), the
command-line flags that connect a process to a run (``flags``), authentication and access control
(``access``), per-run certificates (``certs``), a standalone router (``python -m swarm.transport.router``) and the
process plumbing shared by world, netem and the robots (``runtime``: publishers, presence, signals).

No run logic lives here: what is said on each key is ``swarm.protocol``'s business.
"""
