"""The ice tank's solver, one file per phase (each opens with what it reads and writes):

* :mod:`.layout` -- slots of the parameter, counter, impulse and contact records; helpers
* :mod:`.hydro` -- hydrostatics (exact immersed volume), water drag, vertical damping
* :mod:`.broadphase` -- predict and the uniform grid (counting sort)
* :mod:`.narrowphase` -- floe-floe, floe-hull (3-D) and floe-wall contacts
* :mod:`.contact` -- the contact law and the Jacobi passes (normal, Coulomb cone, split impulse)
* :mod:`.integrate` -- 6-DOF integration, friction states, diagnostics
* :mod:`.fracture` -- bending load and breaking flags
* :mod:`.vessel` -- the planar vessel and the hull load accumulators
* :mod:`.step` -- the step as kernels (serial whole periods, or threaded phases)
"""
