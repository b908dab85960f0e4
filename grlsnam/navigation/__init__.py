"""Navigation (paper Algorithm 3): the belief map and sensing (``sensing``), the stage manager
(``stages``), the physics obstacle slots and the alpha table (``obstacle_slots``), the
sensor/frame/shape policies (``policies``), the secant Gauss-Newton adaptation
(``adaptation``), the meta-policy interface and tokens (``meta_policy``), the navigator itself
(``navigator``), the episode rules and record (``episode``) and the metrics (``metrics``)."""
