"""Physics of planned grasps (``fingerplan.physics``): MuJoCo simulation and cell export.

Works from a plan.json's numbers: per gripped part a MuJoCo model of the gripper housing,
both fingers' module boxes on synchronous force-driven jaws, the part (convex pieces from
CoACD, the plan's mass and the mesh's inertia) and the table, built with ``mujoco.MjSpec``;
the grasp is simulated through descent, closing, lift, accelerations and hold, and judged
holds, slips or drops. This is the only package that imports mujoco; it imports
``fingerplan.model`` and ``fingerplan.geometry`` and is imported only by the front door.
"""
