"""Evaluating controllers: start poses, runs in a scene, the paper's Table 1, BVH export."""
