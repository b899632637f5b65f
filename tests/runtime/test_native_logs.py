"""The stderr filter drops the native libraries' known chatter and nothing else."""

import subprocess
import sys
import textwrap


def test_filtered_stderr_drops_only_known_noise():
    code = textwrap.dedent(
        """
        import os
        from rehablfd.cli.native_logs import filtered_stderr
        with filtered_stderr():
            os.write(2, b"W0000 00:00:1 123 inference_feedback_manager.cc:114] Feedback manager ...\\n")
            os.write(2, b"INFO: Created TensorFlow Lite XNNPACK delegate for CPU.\\n")
            os.write(2, b"bar 1/3\\rbar 2/3\\r")
            os.write(2, b"E0000 a real error\\n")
        os.write(2, b"after\\n")
        """
    )
    err = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, timeout=60, check=False
    ).stderr
    assert b"inference_feedback_manager" not in err and b"XNNPACK" not in err
    assert (
        b"bar 1/3\rbar 2/3\r" in err and b"E0000 a real error" in err and err.endswith(b"after\n")
    )
