# Copyright 2026 The kobuki_mrac authors
#
# Licensed under the Apache License, Version 2.0 (the "License");
# you may not use this file except in compliance with the License.
# You may obtain a copy of the License at
#
#     http://www.apache.org/licenses/LICENSE-2.0
#
# Unless required by applicable law or agreed to in writing, software
# distributed under the License is distributed on an "AS IS" BASIS,
# WITHOUT WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied.
# See the License for the specific language governing permissions and
# limitations under the License.

"""
What the command-line tools share, below :mod:`kobuki_mrac.cli` (which nothing imports).

:mod:`kobuki_mrac.tools.common` holds the one-line user errors, the subcommand parser and
runner and the atomic output folder; :mod:`kobuki_mrac.tools.results` writes a run's trace,
metrics and figures; :mod:`kobuki_mrac.tools.text` formats numbers and Markdown tables for
every tool's printed lines and reports; :mod:`kobuki_mrac.tools.tune_gains` is ``kobuki_mrac
tune-gains``.
"""
