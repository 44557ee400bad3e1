"""The canned dive behind ``hil-bridge emit``: one instrument's byte stream over a scripted dive."""
