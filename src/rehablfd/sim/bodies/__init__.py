"""The rendered people: skeleton (joint centres from arm angles), capsule humanoid, anny human body,
and the exercises' motions."""
