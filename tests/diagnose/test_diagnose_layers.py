"""Layering (issue 17): test cases fly model cards without importing the diagnosis."""

import subprocess
import sys


def test_cases_and_cards_do_not_import_the_diagnosis():
    code = ("import sys, bench.cases.build, bench.plants.cards\n"
            "from bench.plants.cards import ModelCard, card_block\n"
            "card = ModelCard(kind='transfer_function', input='u', output='y', num=[1.0],"
            " den=[1.0, 1.0], effects=[{'name': 'input_delay', 'parameters': {'delay_s': 0.01}}])\n"
            "card_block('plant', card)\n"
            "print(sorted(m for m in sys.modules if m.startswith('bench.diagnose')))\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"
