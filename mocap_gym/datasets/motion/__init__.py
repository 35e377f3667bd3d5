"""Motion: BVH and ASF/AMC readers, retargeting onto our skeleton, resampling, procedural motion."""
