"""The HyTL tasks, one per module (imported lazily through their Gymnasium entry points).

Each task module imports robosuite; this package itself imports nothing, so that
``import hytl_envs`` stays cheap.
"""
