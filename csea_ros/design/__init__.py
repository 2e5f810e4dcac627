"""The actuator design study of chapter 4 (F. Stuhlenmiller, "Design of an Elastic Actuation
System for a Gait-Assistive Active Orthosis for Incomplete Spinal Cord Injured Subjects", Master
thesis, TU Darmstadt, 2016) as a tool: objectives of Table 4.2 for the direct drive and the
elastic actuators with models of increasing detail (Eq 4.3-4.19), the locked-stance concept
(Table 4.9, section 5.4), the maps of Figures 4.10/4.11 and the natural dynamics (Eq 4.10-4.12).

Pure numpy/scipy (matplotlib only for the report); the equations themselves come from
:mod:`csea_ros.model` wherever the model already has them.
"""
