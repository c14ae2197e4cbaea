"""The world: the functional env and its wrappers of the core, the scripted policies, vmapped episodes."""
