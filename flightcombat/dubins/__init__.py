"""The 2D Dubins curriculum: reach a target, reach it around obstacles, then a 2D dogfight.

Cheap worlds where the TD3 + HER learner is proven before it meets JSBSim. Everything is
batched numpy: N vehicles per call, no Python loop over vehicles.
"""
