//! gonio-render: the coherent packet ray tracer (geometry, BVH, camera, lights, integrator). Not built yet: see the renderer issue.
