"""The builtin commands that are plugins: ``dmt batch`` (clips on Ray) and ``dmt studio`` (a
local web page), each registered through ``dmt_register_commands`` like a third party's."""
