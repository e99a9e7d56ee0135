import numpy as np
import pytest
import torch as th

from hoi_agents.adversarial.discriminator import (
    DiscriminatorEncoder,
    RunningNorm,
    discriminator_loss,
    encoder_loss,
    gradient_penalty,
)


def test_gradient_penalty_of_linear_is_norm_squared():
    th.manual_seed(0)
    lin = th.nn.Linear(5, 1)
    x = th.randn(32, 5)
    gp = gradient_penalty(lambda v: lin(v).squeeze(-1), x)
    assert float(gp.detach()) == pytest.approx(float(lin.weight.detach().square().sum()), rel=1e-6)
    gp.backward()  # differentiable w.r.t. the weights: d||w||^2/dw = 2w
    th.testing.assert_close(lin.weight.grad, 2 * lin.weight.detach())


def test_running_norm_matches_numpy(rng):
    norm = RunningNorm(3, clip=100.0)
    chunks = [rng.normal(2.0, 3.0, (n, 3)) for n in (5, 17, 1, 40)]
    for c in chunks:
        norm.update(th.as_tensor(c))
    allx = np.concatenate(chunks)
    np.testing.assert_allclose(norm.mean.numpy(), allx.mean(0), rtol=1e-10)
    np.testing.assert_allclose(norm.var.numpy(), allx.var(0), rtol=1e-10)
    assert norm.mean.dtype == th.float64
    assert set(norm.state_dict()) == {"mean", "var", "count"}
    out = norm(th.as_tensor(allx, dtype=th.float32))
    np.testing.assert_allclose(out.numpy().mean(0), 0.0, atol=1e-4)
    assert float(RunningNorm(1, clip=5.0)(th.tensor([[1e6]]))) == 5.0


def test_shared_trunk_heads_and_unit_encoder():
    model = DiscriminatorEncoder(8, latent_dim=4, hidden=(16, 16, 8), cond_dim=2)
    linear = [m for m in model.trunk if isinstance(m, th.nn.Linear)]
    assert len(linear) == 3  # paper: 3 shared layers, separate final layers
    x, c = th.randn(10, 8), th.randn(10, 2)
    logits, q = model(x, c)
    assert logits.shape == (10,)
    th.testing.assert_close(q.norm(dim=-1), th.ones(10))
    with pytest.raises(ValueError, match="conditioning"):
        model.encode(x)


def test_discriminator_loss_terms_hand_computed():
    model = DiscriminatorEncoder(2, latent_dim=2, hidden=(4,))
    with th.no_grad():
        for p in model.parameters():
            p.zero_()
        model.disc_head.bias.fill_(0.0)
    agent, demo = th.randn(6, 2), th.randn(6, 2)
    loss, stats = discriminator_loss(model, agent, demo, 5.0, 0.01, 1e-4)
    # all logits 0 -> BCE = log 2 for both halves; zero weights -> no penalties
    assert stats["bce"] == pytest.approx(np.log(2.0), rel=1e-6)
    assert stats["grad_penalty"] == 0.0 and stats["logit_reg"] == 0.0
    assert float(loss.detach()) == pytest.approx(np.log(2.0), rel=1e-6)
    with th.no_grad():
        model.disc_head.weight.fill_(1.0)
    _, stats = discriminator_loss(model, agent, demo, 5.0, 0.01, 1e-4)
    assert stats["logit_reg"] == pytest.approx(4.0)


def test_encoder_loss():
    z = th.nn.functional.normalize(th.randn(5, 3), dim=-1)
    assert float(encoder_loss(z, z)) == pytest.approx(-1.0)
    assert float(encoder_loss(-z, z)) == pytest.approx(1.0)


def test_discriminator_learns_to_separate(rng):
    th.manual_seed(0)
    model = DiscriminatorEncoder(2, latent_dim=2, hidden=(16, 16, 16))
    opt = th.optim.Adam(model.parameters(), lr=3e-3)
    demo_all = th.as_tensor(rng.normal(1.0, 0.3, (512, 2)), dtype=th.float32)
    agent_all = th.as_tensor(rng.normal(-1.0, 0.3, (512, 2)), dtype=th.float32)
    model.input_norm.update(th.cat([demo_all, agent_all]))
    for _ in range(150):
        idx = th.as_tensor(rng.integers(0, 512, 64))
        loss, stats = discriminator_loss(model, agent_all[idx], demo_all[idx], 5.0, 0.01, 1e-4)
        opt.zero_grad()
        loss.backward()
        opt.step()
    assert stats["agent_acc"] > 0.95 and stats["demo_acc"] > 0.95
