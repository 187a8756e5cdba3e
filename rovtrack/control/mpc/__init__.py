"""The paper's increment MPC (eqs 41-74): config and results (:mod:`.common`), the condensed
QP (:mod:`.condensed`), the states-as-variables QP (:mod:`.sparse`) and the controller that
uses them (:mod:`.controller`)."""
