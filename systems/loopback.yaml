# The loopback: the hardware station (the LCM side of hardware.yaml) against
# simulated drivers on one in-process memq:// bus -- the simulated arm
# behind Drake's iiwa and WSG LCM driver systems, the simulated plate and
# camera publishing the plate pose, and a simulated relay.  Sends nothing
# off this process.  Every other setting keeps its default (the same plate
# variation, camera noise and seed as `vib2move sim`).
#   vib2move run --scenario loopback --object 1 --goal 10,30,17
station: !LoopbackStation {}
