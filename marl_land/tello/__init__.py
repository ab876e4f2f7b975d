"""A digital twin of the DJI Tello: the Tello SDK 2.0 over UDP, served by a simulated drone.

Unmodified ``djitellopy`` code flies the world's Level II: commands on port 8889 (``protocol``, the SDK's
grammar and replies; ``firmware``, the closed-loop moves on top of the simulator's ``rc`` interface), the
state string at 10 Hz to the client's port 8890 and the camera as H.264 to its port 11111 (``video``).
``twin`` runs the world paced to wall time, ``netns`` gives the twin the Tello's own address
(192.168.10.1) in a network namespace of its own, and ``command`` is ``marl-land tello`` and
``marl-land fly --tello``.

The twin composes the simulator, the environment and Level I's policy, as the runner does; nothing of it
is imported by the simulator, the sensors, perception or the policies.
"""
