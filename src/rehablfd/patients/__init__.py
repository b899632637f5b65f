"""The patient's arm: its joint angles (:mod:`.arm_model`), its range of motion (:mod:`.rom`) and
whether a scaled exercise path fits both (:mod:`.feasibility`)."""
