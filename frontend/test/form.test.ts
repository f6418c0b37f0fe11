import { afterEach, beforeEach, describe, expect, it, vi } from 'vitest';
import type { Preset } from '../src/api';
import { bounds, deepEqual, submitForm } from '../src/form';

const spec = { name: 'ebii', selector: 'boltzmann', goal: { c_s: 0.6, variables: ['energy', 'welfare'] }, qnet: null, triggers: { on_state_change: true } };
const presets = [
  { name: 'random', description: 'Random', paper_ref: 'Table 3, Random', spec: { ...spec, name: 'random', selector: 'random' } },
  { name: 'ebii', description: 'EBII', paper_ref: 'Table 3, EBII', spec },
] as unknown as Preset[];

let calls: { url: string; init: RequestInit }[] = [];
let answer: { status: number; body: unknown } = { status: 201, body: {} };

beforeEach(() => {
  calls = [];
  localStorage.setItem('alec.token', 'tok-123');
  vi.stubGlobal('fetch', async (url: string, init: RequestInit) => {
    calls.push({ url, init });
    return new Response(JSON.stringify(answer.body), { status: answer.status, headers: { 'content-type': 'application/json' } });
  });
});
afterEach(() => {
  vi.unstubAllGlobals();
  document.body.replaceChildren();
});

function mount(onCreated = vi.fn()) {
  const form = submitForm(presets, { onCreated, initialPreset: 'random' });
  document.body.append(form);
  return { form, onCreated };
}
const input = (form: HTMLElement, name: string) => form.querySelector<HTMLInputElement>(`[name="${name}"]`)!;
const errorFor = (form: HTMLElement, key: string) => form.querySelector(`[data-error-for="${key}"]`)!.textContent;
async function submit(form: HTMLFormElement) {
  form.dispatchEvent(new Event('submit', { cancelable: true }));
  await vi.waitFor(() => expect((form.querySelector('button[type=submit]') as HTMLButtonElement).disabled).toBe(false));
  await new Promise((r) => setTimeout(r, 0));
}

describe('submit form', () => {
  it('fills the paper’s protocol (from the server’s schema) in one click, and submits it', async () => {
    const { form } = mount();
    form.querySelector<HTMLButtonElement>('[data-action="paper-protocol"]')!.click();
    expect([input(form, 'trials').value, input(form, 'steps').value, input(form, 'period').value]).toEqual(['100', '3000000', '50000']);
    answer = { status: 201, body: { id: 7, name: 'random' } };
    await submit(form);
    const body = JSON.parse(String(calls[0].init.body));
    expect([body.trials, body.steps, body.period]).toEqual([100, 3_000_000, 50_000]);
  });

  it('sends the preset, the typed numbers and the token', async () => {
    answer = { status: 201, body: { id: 9, name: 'r', status: 'queued' } };
    const { form, onCreated } = mount();
    input(form, 'trials').value = '2';
    input(form, 'steps').value = '2000';
    input(form, 'period').value = '500';
    input(form, 'name').value = 'smoke';
    await submit(form);
    expect(calls).toHaveLength(1);
    expect(calls[0].url).toBe('/api/experiments');
    expect(JSON.parse(String(calls[0].init.body))).toEqual({ preset: 'random', name: 'smoke', trials: 2, steps: 2000, period: 500 });
    expect((calls[0].init.headers as Record<string, string>).Authorization).toBe('Bearer tok-123');
    expect(onCreated).toHaveBeenCalledWith(expect.objectContaining({ id: 9 }));
    expect(form.querySelector('.form-done a')!.getAttribute('href')).toBe('#/experiments/9');
  });

  it('shows a 422 next to the field its loc names', async () => {
    answer = { status: 422, body: { message: 'trials: Input should be greater than or equal to 1', detail: [{ type: 'greater_than_equal', loc: ['body', 'trials'], msg: 'Input should be greater than or equal to 1' }] } };
    const { form } = mount();
    input(form, 'trials').value = '0';
    await submit(form);
    expect(JSON.parse(String(calls[0].init.body)).trials).toBe(0);
    expect(errorFor(form, 'trials')).toBe('Input should be greater than or equal to 1');
    expect(input(form, 'trials').getAttribute('aria-invalid')).toBe('true');
    expect(form.querySelector('.form-general')!.textContent).toBe('');
    // The next submission clears it.
    answer = { status: 201, body: { id: 1, name: 'x' } };
    input(form, 'trials').value = '1';
    await submit(form);
    expect(errorFor(form, 'trials')).toBe('');
  });

  it('submits an edited spec as a custom controller and maps nested locs to the generated input', async () => {
    answer = { status: 422, body: { message: '…', detail: [{ type: 'greater_than_equal', loc: ['body', 'controller', 'goal', 'c_s'], msg: 'Input should be greater than or equal to 0' }] } };
    const { form } = mount();
    const sel = form.querySelector<HTMLSelectElement>('[name="preset"]')!;
    sel.value = 'ebii';
    sel.dispatchEvent(new Event('change'));
    const cs = input(form, 'controller.goal.c_s');
    expect(cs.value).toBe('0.6');
    cs.value = '-1';
    cs.dispatchEvent(new Event('input'));
    expect(form.querySelector('summary')!.textContent).toContain('custom controller');
    await submit(form);
    const body = JSON.parse(String(calls[0].init.body));
    expect(body.preset).toBeUndefined();
    expect(body.controller).toEqual({ ...spec, goal: { ...spec.goal, c_s: -1 } });
    expect(errorFor(form, 'controller.goal.c_s')).toBe('Input should be greater than or equal to 0');
    expect(form.querySelector<HTMLDetailsElement>('details.spec')!.open).toBe(true);
  });

  it('reports unparsable JSON in a list input without calling the server', async () => {
    const { form } = mount();
    const vars = input(form, 'controller.goal.variables');
    vars.value = '[energy';
    await submit(form);
    expect(calls).toHaveLength(0);
    expect(errorFor(form, 'controller.goal.variables')).toMatch(/not valid JSON/);
  });

  it('explains a missing token', async () => {
    answer = { status: 401, body: { detail: 'missing bearer token' } };
    const authErrors = vi.fn();
    document.addEventListener('alec:auth-error', authErrors);
    const { form } = mount();
    await submit(form);
    expect(form.querySelector('.form-general')!.textContent).toMatch(/missing bearer token.*alec token create --role submit/);
    expect(authErrors).toHaveBeenCalled();
  });
});

describe('deepEqual', () => {
  it('compares JSON values structurally', () => {
    expect(deepEqual({ a: [1, { b: null }] }, { a: [1, { b: null }] })).toBe(true);
    expect(deepEqual({ a: 1 }, { a: 1, b: 2 })).toBe(false);
    expect(deepEqual([1], { 0: 1 })).toBe(false);
  });
});

describe('field help', () => {
  it('writes the schema bounds as the form shows them', () => {
    expect(bounds({ exclusiveMinimum: 0, maximum: 100 })).toBe('> 0, ≤ 100');
    expect(bounds({ minimum: 1, maximum: 10_000 })).toBe('≥ 1, ≤ 10,000');
    expect(bounds({ type: 'string' })).toBe('');
    expect(bounds(undefined)).toBe('');
  });

  it('shows each field\'s description and bounds under its input', () => {
    const form = submitForm(presets, { onCreated: () => {} });
    const help = form.querySelector('[data-help-for="trials"]');
    expect(help?.textContent).toMatch(/^Independent trials.*Range: ≥ 1, ≤ 10,000\.$/);
    expect(form.querySelector('[name="trials"]')?.getAttribute('aria-describedby')).toContain(help?.id);
  });
});
