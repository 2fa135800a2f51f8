"""The model and the design: the parameter schema, the signals, the seeded noise streams, the quarter car, the
cost, the road, the scenario, precise integration, the augmented system, the LQG design (structured, with the dense
reference) and the controller and plant as running objects. Imports only :mod:`..common`."""
