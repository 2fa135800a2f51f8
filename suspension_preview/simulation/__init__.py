"""What a design does on a plant, without FMUs: the closed-loop covariance analysis (eq. 52), the batched simulator
(numpy and the compiled loop) and the delay margin. Imports :mod:`..common` and :mod:`..core`."""
